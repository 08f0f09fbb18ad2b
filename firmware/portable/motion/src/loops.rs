//! The building blocks of the cascade: the saturated position law that yields the trapezoid,
//! the slew limiter, and the velocity PID with anti-windup.

/// Speed set-point (signed, same sign as `error`) of a position loop saturated so that the
/// speed profile is a trapezoid: `min(v_max, √(2·a·|e|))` — cruise, then the speed from which a
/// constant deceleration `a` stops exactly on the target — and, within `linear_zone` of the
/// target, the proportional `k·e` with `k = √(2a/zone)` (continuous with the square root,
/// whose gain is infinite at zero). The acceleration side of the trapezoid is the
/// [`slew`] limit applied to this set-point.
pub fn approach_speed(error: f32, v_max: f32, accel: f32, linear_zone: f32) -> f32 {
    let e = libm::fabsf(error);
    let v = if e >= linear_zone {
        libm::sqrtf(2.0 * accel * e)
    } else {
        libm::sqrtf(2.0 * accel / linear_zone) * e
    };
    let v = if v > v_max { v_max } else { v };
    if error < 0.0 {
        -v
    } else {
        v
    }
}

/// `current` moved toward `target` by at most `max_delta` (≥ 0).
pub fn slew(current: f32, target: f32, max_delta: f32) -> f32 {
    let d = target - current;
    if d > max_delta {
        current + max_delta
    } else if d < -max_delta {
        current - max_delta
    } else {
        target
    }
}

/// Time (s) a trapezoidal profile takes over `distance` from rest to rest, at cruise speed
/// `v_max` and acceleration = deceleration `accel` (a triangle when the cruise is never
/// reached). The reference the closed-loop tests compare arrival times with.
pub fn trapezoid_time(distance: f32, v_max: f32, accel: f32) -> f32 {
    let d = libm::fabsf(distance);
    if d * accel >= v_max * v_max {
        d / v_max + v_max / accel
    } else {
        2.0 * libm::sqrtf(d / accel)
    }
}

/// A PID with feed-forward, output clamp and anti-windup by conditional integration: the
/// integral only grows while the output is not saturated in the direction of the error, and
/// it is clamped to the output range, so it never stores more than the actuator can give.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pid {
    /// Proportional gain.
    pub kp: f32,
    /// Integral gain (per second).
    pub ki: f32,
    /// Derivative gain (seconds), on the error.
    pub kd: f32,
    /// Output limit: the output is in `[-out_max, out_max]`.
    pub out_max: f32,
    integral: f32,
    prev_error: Option<f32>,
    last_output: f32,
}

impl Pid {
    /// A PID at rest.
    pub const fn new(kp: f32, ki: f32, kd: f32, out_max: f32) -> Self {
        Pid {
            kp,
            ki,
            kd,
            out_max,
            integral: 0.0,
            prev_error: None,
            last_output: 0.0,
        }
    }

    /// Forgets the integral and the previous error.
    pub fn reset(&mut self) {
        self.integral = 0.0;
        self.prev_error = None;
        self.last_output = 0.0;
    }

    /// The integral term's current contribution to the output.
    pub fn integral(&self) -> f32 {
        self.integral
    }

    /// The last output.
    pub fn output(&self) -> f32 {
        self.last_output
    }

    /// `true` when the last output was at its limit.
    pub fn saturated(&self) -> bool {
        libm::fabsf(self.last_output) >= self.out_max * 0.999
    }

    /// One update over `dt` seconds: returns `ff + kp·e + ∫ki·e + kd·ė`, clamped.
    pub fn update(&mut self, reference: f32, measured: f32, feed_forward: f32, dt: f32) -> f32 {
        let e = reference - measured;
        let d = match self.prev_error {
            Some(prev) if dt > 0.0 => self.kd * (e - prev) / dt,
            _ => 0.0,
        };
        self.prev_error = Some(e);
        let p = self.kp * e;
        let candidate = self.integral + self.ki * e * dt;
        let unsat = feed_forward + p + candidate + d;
        let pushing_further =
            (unsat > self.out_max && e > 0.0) || (unsat < -self.out_max && e < 0.0);
        if !pushing_further {
            self.integral = candidate;
        }
        self.integral = clamp(self.integral, self.out_max);
        let out = clamp(feed_forward + p + self.integral + d, self.out_max);
        self.last_output = out;
        out
    }
}

/// `x` clamped to `[-limit, limit]` (NaN gives 0).
pub fn clamp(x: f32, limit: f32) -> f32 {
    if x > limit {
        limit
    } else if x < -limit {
        -limit
    } else if x.is_nan() {
        0.0
    } else {
        x
    }
}
