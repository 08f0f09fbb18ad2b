//! The cascade: orders, outer position loops, inner wheel velocity loops, motion state.

use core::fmt;

use crate::loops::{approach_speed, slew, Pid};
use crate::odometry::Odometry;
use crate::{wrap_angle, Config, ConfigError, Pose};

/// An order from the IA.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum Order {
    /// Drive forward to the point (mm, table coordinates): turn in place while the target's
    /// bearing is more than the threshold off the heading, then curve toward it.
    Goto {
        /// Target x (mm).
        x_mm: f32,
        /// Target y (mm).
        y_mm: f32,
    },
    /// Turn in place to an absolute heading (rad), the short way round.
    Rotate {
        /// Target heading (rad).
        theta_rad: f32,
    },
    /// Drive straight along the current heading (mm; negative = backwards), holding it.
    Straight {
        /// Signed distance (mm).
        distance_mm: f32,
    },
    /// Decelerate to a standstill where the robot is, and hold it.
    Stop,
}

/// A refused order.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum OrderError {
    /// A coordinate, angle or distance is NaN or infinite.
    NotFinite,
    /// A `Goto` target outside the table (`0..=table_x_mm`, `0..=table_y_mm`).
    OutsideTable {
        /// Target x (mm).
        x_mm: f32,
        /// Target y (mm).
        y_mm: f32,
    },
}

impl fmt::Display for OrderError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            OrderError::NotFinite => f.write_str("motion order: a value is not a finite number"),
            OrderError::OutsideTable { x_mm, y_mm } => {
                write!(
                    f,
                    "motion order: target ({x_mm}, {y_mm}) mm is outside the table"
                )
            }
        }
    }
}

impl core::error::Error for OrderError {}

/// Why the robot is blocked.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum BlockReason {
    /// A wheel moves slower than commanded, or not at all with its motor saturated (against a
    /// wall, held, or its encoder is stuck).
    Stalled,
    /// A wheel moves faster than commanded or the wrong way (something pushes the robot).
    Pushed,
}

/// What the controller is doing (answered to the IA when polled).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum MotionState {
    /// No order yet, or stopped by [`Order::Stop`]: holding zero speed.
    Idle,
    /// Executing an order.
    Moving,
    /// The last order's target is reached (the loops keep holding it).
    Arrived,
    /// Blocked: the motors are off until the next order.
    Blocked(BlockReason),
}

/// Motor duties, fractions of the battery voltage in `[-duty_max, duty_max]`; positive drives
/// the wheel forward.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct Drive {
    /// Left motor duty.
    pub left: f32,
    /// Right motor duty.
    pub right: f32,
}

/// Inner values of the last step, for logs, plots and tests.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Telemetry {
    /// Forward speed set-point after the profile and the slew (mm/s).
    pub v_set: f32,
    /// Angular speed set-point (rad/s).
    pub w_set: f32,
    /// Forward speed the outer loop asked for, before the slew (mm/s).
    pub v_target: f32,
    /// Angular speed asked for, before the slew (rad/s).
    pub w_target: f32,
    /// Left wheel speed set-point (mm/s).
    pub left_ref: f32,
    /// Right wheel speed set-point (mm/s).
    pub right_ref: f32,
    /// Left encoder wheel speed measured over the last period (mm/s).
    pub left_speed: f32,
    /// Right encoder wheel speed measured over the last period (mm/s).
    pub right_speed: f32,
    /// Angular error of the active order (rad, 0 without one).
    pub angle_error: f32,
    /// Distance to the target along the direction of travel (mm, 0 without one).
    pub distance_error: f32,
    /// `true` while turning in place (angular error above the threshold).
    pub turning_in_place: bool,
    /// The duties given.
    pub drive: Drive,
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum Active {
    /// Toward a point; `hold` = the direction of travel held once close to it (angle, its
    /// sine and cosine).
    Point {
        x: f32,
        y: f32,
        reverse: bool,
        hold: Option<(f32, f32, f32)>,
    },
    Heading(f32),
    Stop,
}

/// A held direction of travel with its sine and cosine.
fn held(angle: f32) -> (f32, f32, f32) {
    let (s, c) = crate::trig::sin_cos(angle);
    (angle, s, c)
}

/// Low-pass time constant of the wheel speeds used by arrival and blocked detection (s).
const SPEED_FILTER_S: f32 = 0.02;

/// The motion controller of one differential-drive robot. Call [`step`](Self::step) every
/// [`Config::period_s`] with the encoder counters; apply the returned duties at once.
#[derive(Debug, Clone)]
pub struct Controller {
    config: Config,
    odo: Odometry,
    left: Pid,
    right: Pid,
    active: Option<Active>,
    state: MotionState,
    v_set: f32,
    w_set: f32,
    /// Filtered wheel speeds (mm/s).
    left_filt: f32,
    right_filt: f32,
    filter_alpha: f32,
    block_periods: u32,
    left_off: u32,
    right_off: u32,
    telemetry: Telemetry,
}

impl Controller {
    /// A controller at pose (0, 0, 0), idle; the configuration is validated.
    pub fn new(config: Config) -> Result<Self, ConfigError> {
        config.validate()?;
        let pid = Pid::new(
            config.wheel_kp,
            config.wheel_ki,
            config.wheel_kd,
            config.duty_max,
        );
        let block_periods = libm::ceilf(config.block_time_s / config.period_s) as u32;
        Ok(Controller {
            config,
            odo: Odometry::new(config.mm_per_count(), config.encoder_track_mm),
            left: pid,
            right: pid,
            active: None,
            state: MotionState::Idle,
            v_set: 0.0,
            w_set: 0.0,
            left_filt: 0.0,
            right_filt: 0.0,
            filter_alpha: config.period_s / (config.period_s + SPEED_FILTER_S),
            block_periods: block_periods.max(1),
            left_off: 0,
            right_off: 0,
            telemetry: Telemetry::default(),
        })
    }

    /// The configuration.
    pub fn config(&self) -> &Config {
        &self.config
    }

    /// Changes the profile limits, the wheel gains and the thresholds while running (the IA's
    /// `SetSpeedLimits`, `SetAccelLimits`, `SetPidGains`). The geometry (`period_s`,
    /// `counts_per_rev`, `encoder_wheel_diameter_mm`, `encoder_track_mm`) is the odometry's
    /// and stays as it is, whatever `config` says; the wheel loops keep their integrals.
    /// The whole result is validated first: on an error nothing changes.
    pub fn reconfigure(&mut self, config: Config) -> Result<(), ConfigError> {
        let old = self.config;
        let config = Config {
            period_s: old.period_s,
            counts_per_rev: old.counts_per_rev,
            encoder_wheel_diameter_mm: old.encoder_wheel_diameter_mm,
            encoder_track_mm: old.encoder_track_mm,
            ..config
        };
        config.validate()?;
        for pid in [&mut self.left, &mut self.right] {
            pid.kp = config.wheel_kp;
            pid.ki = config.wheel_ki;
            pid.kd = config.wheel_kd;
            pid.out_max = config.duty_max;
        }
        self.block_periods = (libm::ceilf(config.block_time_s / config.period_s) as u32).max(1);
        self.config = config;
        Ok(())
    }

    /// The odometry pose.
    pub fn pose(&self) -> Pose {
        self.odo.pose()
    }

    /// Sets the odometry pose (e.g. the start position, or after a wall calibration).
    pub fn set_pose(&mut self, pose: Pose) {
        self.odo.set_pose(pose);
    }

    /// The motion state.
    pub fn state(&self) -> MotionState {
        self.state
    }

    /// Inner values of the last step.
    pub fn telemetry(&self) -> &Telemetry {
        &self.telemetry
    }

    /// Takes a new order (it replaces the current one from the current speeds; a blocked
    /// controller drives again). A `Goto` outside the table is refused and changes nothing.
    pub fn command(&mut self, order: Order) -> Result<(), OrderError> {
        let pose = self.odo.pose();
        let active = match order {
            Order::Goto { x_mm, y_mm } => {
                if !x_mm.is_finite() || !y_mm.is_finite() {
                    return Err(OrderError::NotFinite);
                }
                let c = &self.config;
                if !(0.0..=c.table_x_mm).contains(&x_mm) || !(0.0..=c.table_y_mm).contains(&y_mm) {
                    return Err(OrderError::OutsideTable { x_mm, y_mm });
                }
                Active::Point {
                    x: x_mm,
                    y: y_mm,
                    reverse: false,
                    hold: None,
                }
            }
            Order::Rotate { theta_rad } => {
                if !theta_rad.is_finite() {
                    return Err(OrderError::NotFinite);
                }
                Active::Heading(wrap_angle(theta_rad))
            }
            Order::Straight { distance_mm } => {
                if !distance_mm.is_finite() {
                    return Err(OrderError::NotFinite);
                }
                let (s, c) = crate::trig::sin_cos(pose.theta_rad);
                let reverse = distance_mm < 0.0;
                let travel = if reverse {
                    wrap_angle(pose.theta_rad + core::f32::consts::PI)
                } else {
                    pose.theta_rad
                };
                Active::Point {
                    x: pose.x_mm + distance_mm * c,
                    y: pose.y_mm + distance_mm * s,
                    reverse,
                    hold: Some(held(travel)),
                }
            }
            Order::Stop => Active::Stop,
        };
        if matches!(self.state, MotionState::Blocked(_)) {
            self.left.reset();
            self.right.reset();
        }
        self.active = Some(active);
        self.state = MotionState::Moving;
        self.left_off = 0;
        self.right_off = 0;
        Ok(())
    }

    /// One control period: reads the encoder counters (see [`Odometry`] for their
    /// convention), updates the odometry and the loops, returns the motor duties.
    pub fn step(&mut self, left_count: i32, right_count: i32) -> Drive {
        let c = self.config;
        let dt = c.period_s;
        let wheels = self.odo.update(left_count, right_count);
        let left_speed = wheels.left_mm / dt;
        let right_speed = wheels.right_mm / dt;
        self.left_filt += self.filter_alpha * (left_speed - self.left_filt);
        self.right_filt += self.filter_alpha * (right_speed - self.right_filt);
        self.telemetry.left_speed = left_speed;
        self.telemetry.right_speed = right_speed;

        if let MotionState::Blocked(_) = self.state {
            self.telemetry.drive = Drive::default();
            return Drive::default();
        }

        let (v_target, w_target) = self.outer_loops();
        self.v_set = slew(self.v_set, v_target, c.max_accel_mm_s2 * dt);
        self.w_set = slew(self.w_set, w_target, c.max_rot_accel_rad_s2 * dt);

        let half_track = c.encoder_track_mm / 2.0;
        let left_ref = self.v_set - self.w_set * half_track;
        let right_ref = self.v_set + self.w_set * half_track;
        let drive = Drive {
            left: self
                .left
                .update(left_ref, left_speed, c.wheel_kff * left_ref, dt),
            right: self
                .right
                .update(right_ref, right_speed, c.wheel_kff * right_ref, dt),
        };

        let t = &mut self.telemetry;
        t.v_set = self.v_set;
        t.w_set = self.w_set;
        t.v_target = v_target;
        t.w_target = w_target;
        t.left_ref = left_ref;
        t.right_ref = right_ref;
        t.drive = drive;

        if let Some(reason) = self.check_blocked(left_ref, right_ref) {
            self.block(reason);
            return Drive::default();
        }
        self.check_arrived();
        drive
    }

    /// The outer position loops: (forward, angular) speed targets.
    fn outer_loops(&mut self) -> (f32, f32) {
        let c = self.config;
        let pose = self.odo.pose();
        let t = &mut self.telemetry;
        t.turning_in_place = false;
        let rot = |e: f32| {
            approach_speed(
                e,
                c.max_rot_speed_rad_s,
                c.max_rot_accel_rad_s2,
                c.angle_linear_zone_rad,
            )
        };
        match self.active {
            None | Some(Active::Stop) => {
                t.angle_error = 0.0;
                t.distance_error = 0.0;
                (0.0, 0.0)
            }
            Some(Active::Heading(target)) => {
                let e = wrap_angle(target - pose.theta_rad);
                t.angle_error = e;
                t.distance_error = 0.0;
                (0.0, rot(e))
            }
            Some(Active::Point {
                x,
                y,
                reverse,
                ref mut hold,
            }) => {
                let dx = x - pose.x_mm;
                let dy = y - pose.y_mm;
                let dist = libm::sqrtf(dx * dx + dy * dy);
                if hold.is_none() && dist < c.heading_hold_radius_mm {
                    *hold = Some(held(libm::atan2f(dy, dx)));
                }
                let heading = if reverse {
                    wrap_angle(pose.theta_rad + core::f32::consts::PI)
                } else {
                    pose.theta_rad
                };
                // Distance left along the direction of travel (negative once passed): the
                // distance itself while steering toward the target, its projection on the
                // held direction once holding.
                let (travel, e_d) = match *hold {
                    Some((h, sin_h, cos_h)) => (h, dx * cos_h + dy * sin_h),
                    None => (libm::atan2f(dy, dx), dist),
                };
                let e_theta = wrap_angle(travel - heading);
                t.angle_error = e_theta;
                t.distance_error = e_d;
                let abs_e = libm::fabsf(e_theta);
                let sign = if reverse { -1.0 } else { 1.0 };
                if hold.is_none() && abs_e > c.turn_in_place_threshold_rad {
                    t.turning_in_place = true;
                    (0.0, rot(e_theta))
                } else {
                    let factor = 1.0 - abs_e / c.turn_in_place_threshold_rad;
                    let factor = if factor < 0.0 { 0.0 } else { factor };
                    let v = approach_speed(
                        e_d,
                        c.max_speed_mm_s,
                        c.max_accel_mm_s2,
                        c.distance_linear_zone_mm,
                    );
                    (sign * v * factor, rot(e_theta))
                }
            }
        }
    }

    fn check_blocked(&mut self, left_ref: f32, right_ref: f32) -> Option<BlockReason> {
        let c = self.config;
        let mut reason = None;
        // A duty that drives a free wheel at the error threshold or faster: with it, a period
        // without a single count means the wheel (or its encoder) does not turn.
        let driving_duty = c.wheel_kff * c.block_speed_error_mm_s;
        let t = self.telemetry;
        let sides = [
            (
                left_ref,
                self.left_filt,
                self.left.saturated(),
                libm::fabsf(t.drive.left) >= driving_duty && t.left_speed == 0.0,
                &mut self.left_off,
            ),
            (
                right_ref,
                self.right_filt,
                self.right.saturated(),
                libm::fabsf(t.drive.right) >= driving_duty && t.right_speed == 0.0,
                &mut self.right_off,
            ),
        ];
        for (reference, measured, saturated, silent, count) in sides {
            let error = reference - measured;
            let slow = libm::fabsf(measured) < c.block_speed_error_mm_s;
            let off =
                libm::fabsf(error) > c.block_speed_error_mm_s || (saturated && slow) || silent;
            *count = if off { count.saturating_add(1) } else { 0 };
            if *count >= self.block_periods {
                // Faster than asked, or the wrong way (the motor fights it, often saturated).
                let pushed =
                    measured * reference < 0.0 || libm::fabsf(measured) > libm::fabsf(reference);
                let r = if pushed {
                    BlockReason::Pushed
                } else {
                    BlockReason::Stalled
                };
                reason.get_or_insert(r);
            }
        }
        reason
    }

    fn block(&mut self, reason: BlockReason) {
        self.state = MotionState::Blocked(reason);
        self.active = None;
        self.v_set = 0.0;
        self.w_set = 0.0;
        self.left.reset();
        self.right.reset();
        self.telemetry.drive = Drive::default();
    }

    fn check_arrived(&mut self) {
        if self.state != MotionState::Moving {
            return;
        }
        let c = self.config;
        let still = libm::fabsf(self.left_filt) < c.arrive_speed_mm_s
            && libm::fabsf(self.right_filt) < c.arrive_speed_mm_s;
        let pose = self.odo.pose();
        let arrived = match self.active {
            None => false,
            Some(Active::Stop) => {
                if still && self.v_set == 0.0 && self.w_set == 0.0 {
                    self.state = MotionState::Idle;
                }
                false
            }
            Some(Active::Heading(target)) => {
                libm::fabsf(wrap_angle(target - pose.theta_rad)) < c.arrive_angle_rad && still
            }
            Some(Active::Point { x, y, .. }) => {
                let dx = x - pose.x_mm;
                let dy = y - pose.y_mm;
                dx * dx + dy * dy < c.arrive_distance_mm * c.arrive_distance_mm && still
            }
        };
        if arrived {
            self.state = MotionState::Arrived;
        }
    }
}
