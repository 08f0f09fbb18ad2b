//! The robot's chassis in the run: the `emulators::chassis` model driven by one MF board's
//! `Motors` and read back as its `Encoders`, over that board's I/O link, stepped on the run's
//! virtual clock; its ground-truth trajectory and the time of each wall contact are recorded.
use emulators::chassis::{Chassis, GroundPose};

use crate::motion_spec::ChassisSpec;

/// One ground-truth sample.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct TruthSample {
    /// Run time (µs).
    pub t_us: u64,
    /// x (mm).
    pub x_mm: f64,
    /// y (mm).
    pub y_mm: f64,
    /// Heading (rad, not wrapped).
    pub theta_rad: f64,
}

/// The chassis of a run.
pub struct ChassisPlant {
    /// The MF board's bus address.
    pub board: u8,
    model: Chassis,
    /// Ground truth, every [`TRUTH_PERIOD_US`].
    pub truth: Vec<TruthSample>,
    /// Start of each wall contact (µs).
    pub contacts: Vec<u64>,
    in_contact: bool,
    next_truth_us: u64,
    /// From then on (µs) the right encoder reads what it read then.
    stuck_at_us: Option<u64>,
    stuck_right: Option<i32>,
    /// Scenario time zero (µs), once the emulated IA's discovery is over.
    t0_us: Option<u64>,
    /// The duties last set (fractions of the supply).
    duty: (f64, f64),
}

/// Ground-truth sampling period (µs).
pub const TRUTH_PERIOD_US: u64 = 2_000;

impl ChassisPlant {
    /// The chassis of `spec`, at rest at its start pose.
    pub fn new(spec: &ChassisSpec) -> ChassisPlant {
        let pose = GroundPose {
            x_mm: spec.x_mm.into(),
            y_mm: spec.y_mm.into(),
            theta_rad: f64::from(spec.theta_mrad) / 1000.0,
        };
        ChassisPlant {
            board: spec.board,
            model: Chassis::new(spec.model_config(), pose),
            truth: Vec::new(),
            contacts: Vec::new(),
            in_contact: false,
            next_truth_us: 0,
            stuck_at_us: spec.stuck_encoder_at_ms.map(|ms| ms * 1000),
            stuck_right: None,
            t0_us: None,
            duty: (0.0, 0.0),
        }
    }

    /// The scenario's time zero is `t0_us` (the stuck encoder counts from it).
    pub fn set_t0(&mut self, t0_us: u64) {
        self.t0_us.get_or_insert(t0_us);
    }

    /// When the right encoder got stuck (run time, µs), if it did.
    pub fn stuck_since_us(&self) -> Option<u64> {
        let (at, t0) = (self.stuck_at_us?, self.t0_us?);
        self.stuck_right.map(|_| t0 + at)
    }

    /// Steps the model to `now_us`, recording ground truth and wall contacts.
    pub fn step(&mut self, now_us: u64) {
        self.model.step(now_us);
        let contact = self.model.wall_contact();
        if let (Some(c), false) = (contact, self.in_contact) {
            self.contacts.push(c.since_us);
        }
        self.in_contact = contact.is_some();
        if now_us >= self.next_truth_us {
            let p = self.model.pose();
            self.truth.push(TruthSample {
                t_us: now_us,
                x_mm: p.x_mm,
                y_mm: p.y_mm,
                theta_rad: p.theta_rad,
            });
            self.next_truth_us = now_us - now_us % TRUTH_PERIOD_US + TRUTH_PERIOD_US;
        }
    }

    /// The board set its motor duties (1/10000) at `now_us`.
    pub fn on_motors(&mut self, left: i16, right: i16, now_us: u64) {
        self.step(now_us);
        let scale = f64::from(io_link::DUTY_FULL_SCALE);
        self.duty = (f64::from(left) / scale, f64::from(right) / scale);
        self.model.set_duty(self.duty.0, self.duty.1);
    }

    /// The motors' supply is `volts` from `now_us` on (the power board's MOSFET and the
    /// pack's voltage; 0 when the MOSFET is open: the model then shorts the windings, a stop
    /// a little quicker than the freewheel of a real open MOSFET). Without a power board the
    /// supply stays the chassis model's `battery_v`.
    pub fn set_supply_v(&mut self, volts: f64, now_us: u64) {
        self.step(now_us);
        self.model.set_battery_voltage(volts);
    }

    /// The current the two H-bridges draw from the supply (A): each motor's current times
    /// its duty, as an average over the PWM period.
    pub fn supply_current_a(&self) -> f64 {
        let (l, r) = self.model.currents();
        (l * self.duty.0.clamp(-1.0, 1.0)).abs() + (r * self.duty.1.clamp(-1.0, 1.0)).abs()
    }

    /// The encoder counters at `now_us` (the stuck one, once stuck, frozen).
    pub fn encoders(&mut self, now_us: u64) -> (i32, i32) {
        self.step(now_us);
        let (left, right) = self.model.encoder_counts();
        let stuck = match (self.stuck_at_us, self.t0_us) {
            (Some(at), Some(t0)) => now_us >= t0 + at,
            _ => false,
        };
        let right = if stuck {
            *self.stuck_right.get_or_insert(right)
        } else {
            right
        };
        (left, right)
    }

    /// The table's size (mm): x, y.
    pub fn config_table(&self) -> (f64, f64) {
        let c = self.model.config();
        (c.table_x_mm, c.table_y_mm)
    }

    /// The ground-truth pose now.
    pub fn pose(&self) -> GroundPose {
        self.model.pose()
    }
}
