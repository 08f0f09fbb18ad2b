//! `polled`: a board keeps answering the bus master, with no gap over a limit until the end.
use run_format::report::Assertion;

use super::Measured;

/// The longest gap between `node`'s answers (and from its last to the run's end).
pub fn judge(m: &Measured<'_>, node: &str, max_gap_ms: f64) -> Assertion {
    let starts: Vec<u64> = m
        .frames
        .iter()
        .filter(|f| f.node == node && f.latency_ns.is_some())
        .map(|f| f.start_ns)
        .collect();
    let end_ns = m.clock.run_ns;
    let gap_ns = starts.first().map(|_| {
        starts
            .windows(2)
            .map(|w| w[1] - w[0])
            .chain(starts.last().map(|&l| end_ns.saturating_sub(l)))
            .max()
            .unwrap_or(0)
    });
    let limit_ns = run_format::report::ms_to_ns(max_gap_ms);
    Assertion::time(
        format!(
            "{node}: answers the bus master with no gap over {max_gap_ms} ms until the end ({} answers)",
            starts.len()
        ),
        gap_ns.is_some_and(|g| g <= limit_ns),
        gap_ns,
        &[limit_ns],
        m.clock.clock(),
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::trace::TraceFrame;

    fn answer(node: &str, start_ms: u64) -> TraceFrame {
        let start_ns = start_ms * 1_000_000;
        TraceFrame {
            latency_ns: Some(20_000),
            ..TraceFrame::on_bus(node, 1, 0, start_ns, start_ns + 50_000)
        }
    }

    #[test]
    fn a_board_that_falls_silent_before_the_end_fails() {
        let frames = [answer("mf1", 0), answer("mf1", 10), answer("mf1", 20)];
        let mut m = Measured::nothing();
        m.frames = &frames;
        m.clock.run_ns = 25_000_000;
        let a = judge(&m, "mf1", 10.0);
        assert!(a.passed, "{a:?}");
        // Silent from 20 ms to the end at 60 ms.
        m.clock.run_ns = 60_000_000;
        let a = judge(&m, "mf1", 10.0);
        assert!(!a.passed);
        assert_eq!(a.measured, 40_000_000);
        assert_eq!(rig_reports::summary::measured_text(&a), "40 ms");
        assert!(!judge(&m, "mf3", 10.0).passed, "never answered");
    }
}
