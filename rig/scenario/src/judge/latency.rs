//! `latency`: a board's worst answer latency on the wire, against its budget.
use run_format::report::Assertion;
use run_format::stats::Latency;

use super::Measured;

/// `node`'s worst latency on the wire under `max_us`.
pub fn judge(m: &Measured<'_>, node: &str, max_us: f64) -> Assertion {
    let stats = m
        .latency
        .get(node)
        .cloned()
        .and_then(|v| Latency::of(m.clock.clock(), v));
    let limit_ns = run_format::report::us_to_ns(max_us);
    Assertion::time(
        format!(
            "{node}: answer latency < {max_us} µs ({}, on the wire)",
            m.clock.clock()
        ),
        stats.as_ref().is_some_and(|s| s.max_ns < limit_ns),
        stats.as_ref().map(|s| s.max_ns),
        &[limit_ns],
        m.clock.clock(),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_worst_answer_is_judged_and_no_answer_fails() {
        let mut m = Measured::nothing();
        m.latency
            .insert("mf1".into(), vec![20_000, 499_999, 30_000]);
        let a = judge(&m, "mf1", 500.0);
        assert!(a.passed, "{a:?}");
        assert_eq!(a.measured, 499_999);
        assert_eq!(rig_reports::summary::measured_text(&a), "499.999 µs");
        m.latency.insert("mf1".into(), vec![20_000, 500_000]);
        assert!(!judge(&m, "mf1", 500.0).passed, "the budget is strict");
        let none = judge(&m, "mf3", 500.0);
        assert!(!none.passed && none.measured.is_null(), "{none:?}");
    }
}
