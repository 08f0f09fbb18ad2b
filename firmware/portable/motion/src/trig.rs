//! Sine and cosine together in single precision, for the odometry.
//!
//! `libm::sinf`/`cosf` evaluate their kernels in `f64`, which the FPU-less Cortex-M3 does in
//! software: ~1 200 instructions each (measured by `firmware/motion-bench`). The odometry only
//! needs both of one angle, a few radians at most, to `f32` accuracy: one Cody–Waite reduction
//! by π/2 and two short Taylor polynomials, all in `f32`, give both in about the cost of one
//! `libm::sinf`, within 2·10⁻⁷ of the exact values for |x| ≤ 1000 rad. Pure IEEE-754 `f32`
//! arithmetic: the same bits on the host and on the board.

/// `(sin x, cos x)`. NaN and infinities give NaN.
pub fn sin_cos(x: f32) -> (f32, f32) {
    const FRAC_2_PI: f32 = core::f32::consts::FRAC_2_PI;
    // π/2 split so that `k·PIO2_HI` is exact for |k| < 2¹⁵.
    const PIO2_HI: f32 = 1.570_312_5;
    const PIO2_LO: f32 = 4.838_268e-4;
    if !x.is_finite() {
        return (f32::NAN, f32::NAN);
    }
    let kf = x * FRAC_2_PI;
    let k = if kf >= 0.0 {
        (kf + 0.5) as i32
    } else {
        (kf - 0.5) as i32
    };
    let kq = k as f32;
    let r = (x - kq * PIO2_HI) - kq * PIO2_LO;
    let r2 = r * r;
    // |r| ≤ π/4 (a little more from rounding): Taylor to r⁹ for sin, r⁸ for cos.
    let s = r + r
        * r2
        * (-1.0 / 6.0 + r2 * (1.0 / 120.0 + r2 * (-1.0 / 5040.0 + r2 * (1.0 / 362_880.0))));
    let c = 1.0 + r2 * (-0.5 + r2 * (1.0 / 24.0 + r2 * (-1.0 / 720.0 + r2 * (1.0 / 40_320.0))));
    match k & 3 {
        0 => (s, c),
        1 => (c, -s),
        2 => (-s, -c),
        _ => (-c, s),
    }
}
