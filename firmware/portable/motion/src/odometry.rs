//! Odometry from two encoder wheels separate from the driven wheels.

use crate::{wrap_angle, Pose};

/// Dead reckoning from the two encoder wheels, exactly as the issue states it: per wheel
/// `d = ticks·πD/CPR`; `ds = (dR+dL)/2`; `dθ = (dR−dL)/E`; `x += ds·cos(θ+dθ/2)`;
/// `y += ds·sin(θ+dθ/2)`.
///
/// The heading is not accumulated in floating point: it is `θ₀ + (ΣR − ΣL)·(πD/CPR)/E` from the
/// integer count totals since the last [`set_pose`](Self::set_pose), which is the sum of the
/// `dθ` above without its rounding drift. `θ` before and after a step are therefore exact
/// functions of the counts, and `θ+dθ/2` is their mean.
///
/// Counts are the encoder counters as read (any origin, wrapping `i32`: a 16- or 32-bit
/// hardware counter extended to `i32` by the caller); a count increasing means the wheel rolls
/// forward, for both sides.
#[derive(Debug, Clone)]
pub struct Odometry {
    mm_per_count: f32,
    track_mm: f32,
    last: Option<(i32, i32)>,
    /// Count totals since the last `set_pose`.
    total_l: i64,
    total_r: i64,
    theta0: f32,
    x: f32,
    y: f32,
    theta: f32,
}

/// The wheel displacements of one odometry step (mm).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct WheelStep {
    /// Left encoder wheel (mm, forward positive).
    pub left_mm: f32,
    /// Right encoder wheel (mm).
    pub right_mm: f32,
}

impl Odometry {
    /// Odometry at pose (0, 0, 0) with encoder wheels of `mm_per_count` (`πD/CPR`) `track_mm`
    /// apart.
    pub fn new(mm_per_count: f32, track_mm: f32) -> Self {
        Odometry {
            mm_per_count,
            track_mm,
            last: None,
            total_l: 0,
            total_r: 0,
            theta0: 0.0,
            x: 0.0,
            y: 0.0,
            theta: 0.0,
        }
    }

    /// Sets the pose (heading in rad); the counts keep their origin.
    pub fn set_pose(&mut self, pose: Pose) {
        self.x = pose.x_mm;
        self.y = pose.y_mm;
        self.theta0 = pose.theta_rad;
        self.theta = pose.theta_rad;
        self.total_l = 0;
        self.total_r = 0;
    }

    /// The pose, heading wrapped to `(-π, π]`.
    pub fn pose(&self) -> Pose {
        Pose {
            x_mm: self.x,
            y_mm: self.y,
            theta_rad: wrap_angle(self.theta),
        }
    }

    /// The heading, not wrapped (rad): it keeps counting turns.
    pub fn heading_unwrapped(&self) -> f32 {
        self.theta
    }

    /// Integrates one reading of the counters; returns what each wheel travelled since the
    /// previous reading (the first reading only sets the origin and returns zero).
    pub fn update(&mut self, left: i32, right: i32) -> WheelStep {
        let Some((last_l, last_r)) = self.last.replace((left, right)) else {
            return WheelStep::default();
        };
        let ticks_l = left.wrapping_sub(last_l);
        let ticks_r = right.wrapping_sub(last_r);
        let d_l = ticks_l as f32 * self.mm_per_count;
        let d_r = ticks_r as f32 * self.mm_per_count;
        self.total_l += i64::from(ticks_l);
        self.total_r += i64::from(ticks_r);
        let theta_before = self.theta;
        let theta_after =
            self.theta0 + (self.total_r - self.total_l) as f32 * self.mm_per_count / self.track_mm;
        let ds = (d_r + d_l) / 2.0;
        // θ + dθ/2, dθ = (dR − dL)/E = θ_after − θ_before.
        let mid = theta_before + (theta_after - theta_before) / 2.0;
        let (sin_mid, cos_mid) = crate::trig::sin_cos(mid);
        self.x += ds * cos_mid;
        self.y += ds * sin_mid;
        self.theta = theta_after;
        WheelStep {
            left_mm: d_l,
            right_mm: d_r,
        }
    }
}
