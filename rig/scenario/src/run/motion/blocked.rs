//! The `blocked` expectation: the board reports `MotionStatus Blocked` on the wire within
//! `within_ms` of what blocked it ([`super::contact::blocking_cause_ms`]), and not before.
use bus_protocol::{Message, MotionState};

use super::common::time_assertion;
use super::frames::BoardFrame;
use crate::report::Assertion;

/// The board's first `MotionStatus Blocked` on the wire (run ms).
pub fn first_report_ms(frames: &[BoardFrame]) -> Option<f64> {
    frames
        .iter()
        .find(|f| matches!(&f.message, Message::MotionStatus(s) if s.state == MotionState::Blocked))
        .map(|f| f.t_us / 1e3)
}

/// Reported blocked within `within_ms` of the cause (a report before the cause, or none, fails).
pub fn judge(cause_ms: Option<f64>, reported_ms: Option<f64>, within_ms: f64) -> Assertion {
    let delay_ns = match (cause_ms, reported_ms) {
        (Some(c), Some(b)) if b >= c => Some(((b - c) * 1e6).round() as u64),
        _ => None,
    };
    let limit_ns = run_format::report::ms_to_ns(within_ms);
    time_assertion(
        "blocked reported after the wall contact (or the stuck encoder)".into(),
        delay_ns.is_some_and(|d| d <= limit_ns),
        delay_ns.map_or_else(
            || format!("contact {cause_ms:?} ms, blocked reported {reported_ms:?} ms").into(),
            Into::into,
        ),
        limit_ns,
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use bus_protocol::{MotionStatus, PoseReport};

    fn status(t_us: f64, state: MotionState) -> BoardFrame {
        BoardFrame {
            t_us,
            message: MotionStatus { state }.into(),
        }
    }

    #[test]
    fn the_first_blocked_status_is_the_report() {
        let frames = [
            status(1000.0, MotionState::Moving),
            BoardFrame {
                t_us: 1500.0,
                message: PoseReport {
                    x_mm: 1,
                    y_mm: 2,
                    theta_mrad: 3,
                }
                .into(),
            },
            status(2_100_000.0, MotionState::Blocked),
            status(2_200_000.0, MotionState::Blocked),
        ];
        assert_eq!(first_report_ms(&frames), Some(2100.0));
        assert_eq!(first_report_ms(&frames[..2]), None);
    }

    #[test]
    fn blocked_must_follow_the_cause_within_the_limit() {
        let ok = judge(Some(2000.0), Some(2150.0), 200.0);
        assert!(ok.passed && ok.measured == 150_000_000, "{ok:?}");
        let late = judge(Some(2000.0), Some(2250.0), 200.0);
        assert!(!late.passed && late.measured == 250_000_000, "{late:?}");
        let early = judge(Some(2000.0), Some(1900.0), 200.0);
        assert!(!early.passed && early.measured.is_string(), "{early:?}");
        assert!(!judge(Some(2000.0), None, 200.0).passed, "never reported");
        assert!(
            !judge(None, Some(2000.0), 200.0).passed,
            "nothing blocked it"
        );
    }
}
