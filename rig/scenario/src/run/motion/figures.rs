//! What the motion judges report: the figures of `report.json`'s `motion`, and the board's
//! state lines they read from its log.
use rig_qemu::LogLine;
use serde::Serialize;

/// The board's odometry at a state change, from its log (guest time, µs).
#[derive(Debug, Clone, Copy, Serialize)]
pub struct StateLine {
    /// Board time, µs.
    pub t_us: u64,
    /// `idle`, `moving`, `arrived`, `blocked`.
    pub state: &'static str,
    /// Odometry x (mm).
    pub x_mm: f64,
    /// Odometry y (mm).
    pub y_mm: f64,
    /// Odometry heading (mrad).
    pub theta_mrad: f64,
}

/// One judged leg.
#[derive(Debug, Clone, Serialize)]
pub struct Leg {
    /// Index of the stimulus.
    pub stimulus: usize,
    /// The target: (x, y) mm, or the heading (mrad) for a rotation.
    pub target: String,
    /// Time from the order on the wire until the chassis came to rest (ground truth: from then
    /// to the end of the leg it stays within [`REST_MM`](super::common::REST_MM) and
    /// [`REST_RAD`](super::common::REST_RAD) of where it ends),
    /// ms; only for a leg the board reported arrived.
    pub time_ms: Option<f64>,
    /// The same as the board's log says it (its `motion state=arrived` line): a cross-check.
    pub board_time_ms: Option<f64>,
    /// The trapezoid's theoretical time, ms.
    pub theoretical_ms: f64,
    /// Odometry to target at arrival (mm; mrad for a rotation).
    pub final_error: Option<f64>,
    /// Ground truth past the target along the leg (mm).
    pub overshoot_mm: Option<f64>,
    /// Ground truth against odometry at arrival (mm).
    pub truth_vs_odometry_mm: Option<f64>,
}

/// The motion figures of a run (in `report.json`).
#[derive(Debug, Clone, Default, Serialize)]
pub struct MotionFigures {
    /// Each leg.
    pub legs: Vec<Leg>,
    /// First wall contact of the chassis (run time, ms).
    pub wall_contact_ms: Option<f64>,
    /// First `MotionStatus Blocked` on the wire (run time, ms).
    pub blocked_reported_ms: Option<f64>,
    /// When the stuck encoder stopped counting (run time, ms).
    pub encoder_stuck_ms: Option<f64>,
    /// The board's state changes with its odometry.
    pub states: Vec<StateLine>,
    /// The SVG of the run (written to `trajectory.svg`, not in `report.json`).
    #[serde(skip)]
    pub svg: String,
}

/// A `motion state=<s> x_mm=<f> y_mm=<f> theta_mrad=<f>` line of the board's, from its
/// fields (the defmt statement's named values), not its text.
pub fn state_line(line: &LogLine) -> Option<StateLine> {
    if line.tag() != "motion" {
        return None;
    }
    let state = ["idle", "moving", "arrived", "blocked"]
        .into_iter()
        .find(|s| line.field("state") == Some(s))?;
    Some(StateLine {
        t_us: line.guest_us?,
        state,
        x_mm: line.field_f64("x_mm")?,
        y_mm: line.field_f64("y_mm")?,
        theta_mrad: line.field_f64("theta_mrad")?,
    })
}
