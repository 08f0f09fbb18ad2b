//! Configuration of the controller and its validation.

use core::fmt;

/// Everything the controller needs to know about the robot and how it should drive.
///
/// Units: millimetres, radians, seconds; duties are fractions of the battery voltage.
/// [`Config::validate`] (called by [`Controller::new`](crate::Controller::new)) refuses values
/// that make no sense with an error naming the field.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct Config {
    /// Control period (s): time between two calls of [`Controller::step`](crate::Controller::step).
    pub period_s: f32,
    /// Encoder counts per revolution of an encoder wheel (quadrature edges, i.e. 4 × lines).
    pub counts_per_rev: u32,
    /// Diameter of the encoder wheels (mm).
    pub encoder_wheel_diameter_mm: f32,
    /// Distance between the two encoder wheels' contact points (mm): the odometry's `E`.
    pub encoder_track_mm: f32,
    /// Cruise (maximum) forward speed (mm/s).
    pub max_speed_mm_s: f32,
    /// Forward acceleration and deceleration (mm/s²): the trapezoid's slopes.
    pub max_accel_mm_s2: f32,
    /// Maximum rotation speed (rad/s), used while turning in place.
    pub max_rot_speed_rad_s: f32,
    /// Angular acceleration and deceleration (rad/s²).
    pub max_rot_accel_rad_s2: f32,
    /// Below this distance error (mm) the distance loop is linear (`k·e`, `k = √(2a/zone)`,
    /// continuous with the deceleration branch `√(2a|e|)`) instead of the square root whose
    /// gain is infinite at zero.
    pub distance_linear_zone_mm: f32,
    /// Below this angular error (rad) the rotation loop is linear (as the distance loop).
    pub angle_linear_zone_rad: f32,
    /// Angular error (rad) above which the robot turns in place at full rotation speed without
    /// advancing; below it, forward speed rises as the angular error falls.
    pub turn_in_place_threshold_rad: f32,
    /// Distance to the target (mm) under which a `Goto` stops steering toward it (the bearing
    /// of a point under the robot is meaningless) and holds its heading.
    pub heading_hold_radius_mm: f32,
    /// A `Goto` or `Straight` is arrived when the odometry pose is this close to the target (mm).
    pub arrive_distance_mm: f32,
    /// A `Rotate` is arrived when the heading is this close to the target (rad).
    pub arrive_angle_rad: f32,
    /// ... and the measured forward speed (mm/s) and wheel speeds are below this.
    pub arrive_speed_mm_s: f32,
    /// Wheel velocity loops: feed-forward (duty per mm/s of wheel speed).
    pub wheel_kff: f32,
    /// Wheel velocity loops: proportional gain (duty per mm/s of error).
    pub wheel_kp: f32,
    /// Wheel velocity loops: integral gain (duty per mm of accumulated error).
    pub wheel_ki: f32,
    /// Wheel velocity loops: derivative gain (duty per mm/s² of error change).
    pub wheel_kd: f32,
    /// Largest duty given to a motor, `(0, 1]`.
    pub duty_max: f32,
    /// A wheel is off its speed set-point when they differ by more than this (mm/s)...
    pub block_speed_error_mm_s: f32,
    /// ... and it is blocked when that lasts this long (s), or when its motor is saturated
    /// without the wheel moving, or driven at `wheel_kff × block_speed_error_mm_s` or more
    /// without a single count (a stuck encoder), for as long.
    pub block_time_s: f32,
    /// Table length along x (mm): targets must lie in `0..=table_x_mm`.
    pub table_x_mm: f32,
    /// Table width along y (mm): targets must lie in `0..=table_y_mm`.
    pub table_y_mm: f32,
}

impl Config {
    /// A robot with the encoder wheels (14 400 counts/rev, 55 mm, 290 mm apart), a
    /// 500 Hz loop (see below), 0.5 m/s cruise at 1 m/s², 3 rad/s turning at 10 rad/s², on the
    /// 3000 × 2000 mm table. The wheel gains suit the default chassis model of the
    /// `emulators` crate (1.08 m/s no-load at full duty, ~55 ms mechanical time constant).
    ///
    /// **Loop rate: 500 Hz, both cascades.** One step costs 9 300 Cortex-M3 instructions on
    /// average and 12 800 at worst (`firmware/motion-bench`): 5.3 % of a 120 MHz LPC1769 at
    /// 500 Hz counting one cycle per instruction, against 10.7 % at 1 kHz, over the 10 % goal
    /// before the bus slave and the AX-12 sequencer get their share. 500 Hz is still 30 times
    /// the wheel loops' ~100 rad/s bandwidth and 25 samples per mechanical time constant, and at
    /// 2 ms a count is 6 mm/s of speed resolution rather than 12; the host closed loop meets
    /// every number of the issue at 500 Hz as at 1 kHz.
    pub const DEFAULT: Config = Config {
        period_s: 0.002,
        counts_per_rev: 14_400,
        encoder_wheel_diameter_mm: 55.0,
        encoder_track_mm: 290.0,
        max_speed_mm_s: 500.0,
        max_accel_mm_s2: 1000.0,
        max_rot_speed_rad_s: 3.0,
        max_rot_accel_rad_s2: 10.0,
        distance_linear_zone_mm: 3.0,
        angle_linear_zone_rad: 0.02,
        turn_in_place_threshold_rad: 0.35,
        heading_hold_radius_mm: 20.0,
        arrive_distance_mm: 0.5,
        arrive_angle_rad: 0.002,
        arrive_speed_mm_s: 5.0,
        wheel_kff: 1.0 / 1000.0,
        wheel_kp: 0.004,
        wheel_ki: 0.08,
        wheel_kd: 0.0,
        duty_max: 1.0,
        block_speed_error_mm_s: 150.0,
        block_time_s: 0.1,
        table_x_mm: 3000.0,
        table_y_mm: 2000.0,
    };

    /// Checks every field; the first that makes no sense is named in the error.
    pub fn validate(&self) -> Result<(), ConfigError> {
        use Problem::*;
        let positive = [
            ("period_s", self.period_s),
            ("encoder_wheel_diameter_mm", self.encoder_wheel_diameter_mm),
            ("encoder_track_mm", self.encoder_track_mm),
            ("max_speed_mm_s", self.max_speed_mm_s),
            ("max_accel_mm_s2", self.max_accel_mm_s2),
            ("max_rot_speed_rad_s", self.max_rot_speed_rad_s),
            ("max_rot_accel_rad_s2", self.max_rot_accel_rad_s2),
            ("distance_linear_zone_mm", self.distance_linear_zone_mm),
            ("angle_linear_zone_rad", self.angle_linear_zone_rad),
            (
                "turn_in_place_threshold_rad",
                self.turn_in_place_threshold_rad,
            ),
            ("heading_hold_radius_mm", self.heading_hold_radius_mm),
            ("arrive_distance_mm", self.arrive_distance_mm),
            ("arrive_angle_rad", self.arrive_angle_rad),
            ("arrive_speed_mm_s", self.arrive_speed_mm_s),
            ("duty_max", self.duty_max),
            ("block_speed_error_mm_s", self.block_speed_error_mm_s),
            ("block_time_s", self.block_time_s),
            ("table_x_mm", self.table_x_mm),
            ("table_y_mm", self.table_y_mm),
        ];
        let non_negative = [
            ("wheel_kff", self.wheel_kff),
            ("wheel_kp", self.wheel_kp),
            ("wheel_ki", self.wheel_ki),
            ("wheel_kd", self.wheel_kd),
        ];
        for (field, value) in positive.into_iter().chain(non_negative) {
            if !value.is_finite() {
                return Err(ConfigError::new(field, value, NotFinite));
            }
        }
        for (field, value) in positive {
            if value <= 0.0 {
                return Err(ConfigError::new(field, value, NotPositive));
            }
        }
        for (field, value) in non_negative {
            if value < 0.0 {
                return Err(ConfigError::new(field, value, Negative));
            }
        }
        if self.counts_per_rev == 0 {
            return Err(ConfigError::new("counts_per_rev", 0.0, NotPositive));
        }
        if self.wheel_kp == 0.0 && self.wheel_ki == 0.0 {
            return Err(ConfigError::new("wheel_kp", 0.0, NoFeedback));
        }
        let upper = [
            ("duty_max", self.duty_max, 1.0),
            (
                "turn_in_place_threshold_rad",
                self.turn_in_place_threshold_rad,
                core::f32::consts::PI,
            ),
            // The loops must have at least a few periods to act before blocking is declared.
            ("period_s", self.period_s, self.block_time_s / 4.0),
        ];
        for (field, value, max) in upper {
            if value > max {
                return Err(ConfigError::new(field, value, AboveMax(max)));
            }
        }
        Ok(())
    }

    /// Distance travelled by an encoder wheel per count (mm): `πD/CPR`.
    pub fn mm_per_count(&self) -> f32 {
        core::f32::consts::PI * self.encoder_wheel_diameter_mm / self.counts_per_rev as f32
    }
}

impl Default for Config {
    fn default() -> Self {
        Self::DEFAULT
    }
}

/// What is wrong with a configuration field.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum Problem {
    /// NaN or infinite.
    NotFinite,
    /// Zero or negative where only a positive value makes sense (a period, a limit, a size).
    NotPositive,
    /// Negative where zero is allowed (a gain).
    Negative,
    /// Above the largest sensible value (given).
    AboveMax(f32),
    /// Both `wheel_kp` and `wheel_ki` are zero: the wheel loops would not be loops.
    NoFeedback,
}

/// A configuration refused by [`Config::validate`], naming the field.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct ConfigError {
    /// The field's name in [`Config`].
    pub field: &'static str,
    /// Its value.
    pub value: f32,
    /// What is wrong with it.
    pub problem: Problem,
}

impl ConfigError {
    const fn new(field: &'static str, value: f32, problem: Problem) -> Self {
        ConfigError {
            field,
            value,
            problem,
        }
    }
}

impl fmt::Display for ConfigError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "motion config: `{}` = {}: ", self.field, self.value)?;
        match self.problem {
            Problem::NotFinite => f.write_str("must be a finite number"),
            Problem::NotPositive => f.write_str("must be > 0"),
            Problem::Negative => f.write_str("must be >= 0"),
            Problem::AboveMax(max) => write!(f, "must be <= {max}"),
            Problem::NoFeedback => f.write_str("`wheel_kp` and `wheel_ki` cannot both be 0"),
        }
    }
}

impl core::error::Error for ConfigError {}
