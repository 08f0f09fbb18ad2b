//! The motion figures of `report.json`: each judged leg of a motion scenario, the wall
//! contact, the blocked report and the board's state changes.
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

/// The motion figures of a run.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(default)]
pub struct Motion {
    /// Each judged leg.
    pub legs: Vec<Leg>,
    /// First wall contact of the chassis (ground truth), ns of run time.
    pub wall_contact_ns: Option<u64>,
    /// First `MotionStatus Blocked` on the wire, ns of run time.
    pub blocked_reported_ns: Option<u64>,
    /// When the stuck encoder stopped counting, ns of run time.
    pub encoder_stuck_ns: Option<u64>,
    /// The board's state changes with its odometry (guest clock).
    pub states: Vec<StateLine>,
}

/// One judged leg.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct Leg {
    /// The stimulus that ordered it.
    pub stimulus: usize,
    /// The target: (x, y) mm, or the heading (mrad) for a rotation.
    pub target: String,
    /// From the order on the wire until the chassis came to rest (ground truth), ns; only for
    /// a leg the board reported arrived.
    pub time_ns: Option<u64>,
    /// The same as the board's log says it: a cross-check (guest clock), ns.
    pub board_time_ns: Option<u64>,
    /// The rig's own theoretical time for the leg (profile from the spec's limits), ns.
    pub theoretical_ns: u64,
    /// Odometry to target at arrival (mm; mrad for a rotation).
    pub final_error: Option<f64>,
    /// Ground truth past the target along the leg (mm).
    pub overshoot_mm: Option<f64>,
    /// Ground truth against odometry at arrival (mm).
    pub truth_vs_odometry_mm: Option<f64>,
}

/// The board's odometry at a state change (guest clock).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct StateLine {
    /// Board time, ns.
    pub t_ns: u64,
    /// `idle`, `moving`, `arrived`, `blocked`.
    pub state: String,
    /// Odometry x (mm).
    pub x_mm: f64,
    /// Odometry y (mm).
    pub y_mm: f64,
    /// Odometry heading (mrad).
    pub theta_mrad: f64,
}
