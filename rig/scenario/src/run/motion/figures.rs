//! What the motion judges report: the figures of `report.json`'s `motion`, and the board's
//! state lines they read from its log.
use rig_qemu::LogLine;
use serde::Serialize;

/// The board's odometry at a state change: from its log (guest time, full precision), or for a
/// board whose log the rig cannot read (a native board) from the wire ([`states_on_the_wire`]).
#[derive(Debug, Clone, Copy, Serialize)]
pub struct StateLine {
    /// Board time (from its log), else wire time of its `MotionStatus` (run time), µs.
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

/// One judged leg: the run format's (whole ns), made by the legs judge, read by `report.json`.
pub use run_format::motion::Leg;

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

/// The board's state changes as the wire shows them: each `MotionStatus` it sent (at the wire
/// end of its frame), with the odometry of the `PoseReport` nearest to it in time (whole mm
/// and mrad: the bus's resolution). For a board that logs no state lines.
pub fn states_on_the_wire(frames: &[super::frames::BoardFrame]) -> Vec<StateLine> {
    use bus_protocol::{Message, MotionState};
    let poses: Vec<(f64, f64, f64, f64)> = frames
        .iter()
        .filter_map(|f| match &f.message {
            Message::PoseReport(p) => Some((
                f.t_us,
                f64::from(p.x_mm),
                f64::from(p.y_mm),
                f64::from(p.theta_mrad),
            )),
            _ => None,
        })
        .collect();
    frames
        .iter()
        .filter_map(|f| {
            let Message::MotionStatus(s) = &f.message else {
                return None;
            };
            let state = match s.state {
                MotionState::Idle => "idle",
                MotionState::Moving => "moving",
                MotionState::Arrived => "arrived",
                _ => "blocked",
            };
            let &(_, x_mm, y_mm, theta_mrad) = poses
                .iter()
                .min_by(|a, b| (a.0 - f.t_us).abs().total_cmp(&(b.0 - f.t_us).abs()))?;
            Some(StateLine {
                t_us: f.t_us as u64,
                state,
                x_mm,
                y_mm,
                theta_mrad,
            })
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::run::motion::frames::BoardFrame;
    use bus_protocol::{MotionState, MotionStatus, PoseReport};

    #[test]
    fn the_wire_gives_each_status_with_the_nearest_pose() {
        let pose = |t_us: f64, x_mm: i16| BoardFrame {
            t_us,
            message: PoseReport {
                x_mm,
                y_mm: 700,
                theta_mrad: -1569,
            }
            .into(),
        };
        let status = |t_us: f64, state| BoardFrame {
            t_us,
            message: MotionStatus { state }.into(),
        };
        let frames = [
            status(1_000.0, MotionState::Moving),
            pose(90_000.0, 1500),
            pose(190_000.0, 2000),
            status(190_400.0, MotionState::Arrived),
        ];
        let states = states_on_the_wire(&frames);
        let got: Vec<(u64, &str, f64)> = states.iter().map(|s| (s.t_us, s.state, s.x_mm)).collect();
        assert_eq!(
            got,
            [(1_000, "moving", 1500.0), (190_400, "arrived", 2000.0)]
        );
        assert_eq!(states[1].theta_mrad, -1569.0);
        assert!(
            states_on_the_wire(&frames[..1]).is_empty(),
            "no pose, no state line"
        );
    }
}
