//! # Motion control of the multi-function board
//!
//! The seed's cascade PID (`DESIGN.md` §2), `no_std`, allocation-free, panic-free, written
//! once for the MF firmware and the rig:
//!
//! - **Odometry** ([`Odometry`]) from two encoder wheels separate from the driven wheels.
//! - **Outer position loops**, rotation and distance, saturated so that the speed profile is a
//!   trapezoid ([`loops::approach_speed`], then [`loops::slew`]): cruise at
//!   [`Config::max_speed_mm_s`], slopes at [`Config::max_accel_mm_s2`]. Above
//!   [`Config::turn_in_place_threshold_rad`] of angular error the robot turns in place at full
//!   rotation speed without advancing; below it the forward speed is the distance loop's times
//!   `1 − |e_θ|/threshold`, so it rises as the angular error falls and the path curves toward the
//!   target (the seed's illustration).
//! - **Inner velocity loops**, one per motor, on the encoder wheel speeds: feed-forward + PI
//!   ([`loops::Pid`]) with anti-windup by conditional integration.
//! - **Motion state** ([`MotionState`]): moving, arrived, blocked (a wheel off its speed
//!   set-point, or saturated without moving, for [`Config::block_time_s`]: against a wall,
//!   pushed, or a stuck encoder); blocked turns the motors off until the next order.
//!
//! [`Controller::step`] is the whole control step: call it every [`Config::period_s`] from a
//! hardware timer with the two encoder counters, apply the two duties it returns.
//!
//! ## Why `f32` on an FPU-less Cortex-M3 (decision)
//!
//! The arithmetic is single-precision floating point, in software on the Cortex-M3
//! (`compiler-builtins`' `__aeabi_f*`), with `atan2f`/`sqrtf` from the pure-Rust `libm` crate
//! and the odometry's sine and cosine from [`trig::sin_cos`] (all `f32`; `libm`'s `sinf`
//! works in `f64`, twice the price in software).
//!
//! - **Cost.** One step is about a hundred float operations (~50-65 instructions each in
//!   software), two `sqrtf` (~220), one `atan2f` (~1 260) and one [`trig::sin_cos`] (~1 750):
//!   9 300 Cortex-M3 instructions on average, 12 800 at worst, measured under QEMU by
//!   `firmware/motion-bench`; 5.3 % of a 120 MHz core at the 500 Hz loop (see
//!   [`Config::DEFAULT`] for the rate).
//!   Fixed point would be cheaper per operation but needs its own trigonometry, square root
//!   and, above all, a scale per quantity chosen against overflow (positions to 3 m at µm
//!   resolution, gains from 10⁻³ to 10², speeds squared in the profile): a class of bugs
//!   the budget does not justify.
//! - **Precision.** `f32`'s 24-bit mantissa resolves 0.25 µm at 3 m, far below a count
//!   (12 µm) and the millimetre the issue asks for. The heading, where drift would matter most,
//!   is recomputed from the integer count totals every step instead of being accumulated.
//! - **Determinism.** `+ − × ÷ √` are IEEE-754 exact on both targets and `libm` is the same Rust
//!   code on both (the host does not use its own `sinf`), so the rig's native run and the board
//!   compute the same bits from the same counts.
//!
//! ## Units and conventions
//!
//! Millimetres, radians, seconds. Table coordinates: origin at a corner, x along the 3000 mm
//! side, y along the 2000 mm side, heading counter-clockwise from +x. Encoder counts increase
//! when a wheel rolls forward; duties are fractions of the battery voltage, positive forward.
#![no_std]
#![warn(missing_docs)]

pub mod config;
pub mod controller;
pub mod loops;
pub mod odometry;
pub mod trig;

pub use config::{Config, ConfigError, Problem};
pub use controller::{BlockReason, Controller, Drive, MotionState, Order, OrderError, Telemetry};
pub use odometry::{Odometry, WheelStep};

/// A pose on the table.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct Pose {
    /// x (mm).
    pub x_mm: f32,
    /// y (mm).
    pub y_mm: f32,
    /// Heading (rad), counter-clockwise from +x.
    pub theta_rad: f32,
}

impl Pose {
    /// A pose.
    pub const fn new(x_mm: f32, y_mm: f32, theta_rad: f32) -> Self {
        Pose {
            x_mm,
            y_mm,
            theta_rad,
        }
    }
}

/// `angle` wrapped to `(-π, π]` (NaN stays NaN).
pub fn wrap_angle(angle: f32) -> f32 {
    use core::f32::consts::PI;
    const TAU: f32 = 2.0 * PI;
    if angle > -PI && angle <= PI {
        return angle;
    }
    let a = angle - TAU * libm::floorf((angle + PI) / TAU);
    // `a` is in [-π, π) up to rounding; move the -π end to π.
    if a <= -PI {
        a + TAU
    } else if a > PI {
        a - TAU
    } else {
        a
    }
}
