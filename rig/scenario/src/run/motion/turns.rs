//! The `turns-in-place` expectation: after a `goto` whose target is behind the robot, the
//! chassis (ground truth) travels at most `max_mm` until its heading is within the spec's
//! turn-in-place threshold (`[chassis.limits] turn_in_place_mrad`) of the target's bearing.
use super::common::{assertion, round, wrap};
use crate::chassis_plant::TruthSample;
use crate::report::Assertion;

/// Ground-truth distance travelled from `sent_us` until the heading is within `threshold_rad`
/// of the bearing to `target` (`None`: it never came round).
pub fn travel_until_facing(
    truth: &[TruthSample],
    sent_us: u64,
    target: (f64, f64),
    threshold_rad: f64,
) -> Option<f64> {
    let mut samples = truth.iter().filter(|s| s.t_us >= sent_us);
    let start = samples.next()?;
    std::iter::once(start).chain(samples).find_map(|s| {
        let bearing = (target.1 - s.y_mm).atan2(target.0 - s.x_mm);
        (wrap(bearing - s.theta_rad).abs() <= threshold_rad)
            .then(|| (s.x_mm - start.x_mm).hypot(s.y_mm - start.y_mm))
    })
}

/// Stimulus `stimulus` turned in place: `moved` (from [`travel_until_facing`]) at most `max_mm`.
pub fn judge(stimulus: usize, moved: Option<f64>, max_mm: f64, threshold_rad: f64) -> Assertion {
    assertion(
        format!(
            "stimulus {stimulus}: turns in place first (ground-truth travel until the heading is within {threshold_rad:.2} rad of the target's bearing)"
        ),
        moved.is_some_and(|m| m <= max_mm),
        moved.map_or("the heading never came round".into(), |m| round(m, 1000.0).into()),
        max_mm,
        "mm",
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Facing +x at (0, 0), target at (-1000, 0): turning by π over 1 s, advancing `mm_per_rad`
    /// per radian turned, then driving.
    fn turning(mm_per_rad: f64) -> Vec<TruthSample> {
        (0..=500u32)
            .map(|k| {
                let th = std::f64::consts::PI * (f64::from(k) / 500.0);
                TruthSample {
                    t_us: 100_000 + u64::from(k) * 2000,
                    x_mm: mm_per_rad * th,
                    y_mm: 0.0,
                    theta_rad: th,
                }
            })
            .collect()
    }

    #[test]
    fn travel_counts_until_the_heading_is_within_the_threshold() {
        // Within 0.35 rad of π from π - 0.35 on: (π - 0.35) × 2 mm travelled.
        let m = travel_until_facing(&turning(2.0), 100_000, (-1000.0, 0.0), 0.35).unwrap();
        let want = 2.0 * (std::f64::consts::PI - 0.35);
        assert!((m - want).abs() < 0.02, "{m} against {want}");
        let a = judge(0, Some(m), 5.0, 0.35);
        assert!(!a.passed, "{a:?}");
        let still = travel_until_facing(&turning(0.0), 100_000, (-1000.0, 0.0), 0.35);
        assert!(judge(0, still, 5.0, 0.35).passed);
    }

    #[test]
    fn a_narrower_threshold_needs_more_turning() {
        let wide = travel_until_facing(&turning(1.0), 0, (-1000.0, 0.0), 1.0).unwrap();
        let narrow = travel_until_facing(&turning(1.0), 0, (-1000.0, 0.0), 0.1).unwrap();
        assert!(narrow > wide + 0.8, "{narrow} {wide}");
    }

    #[test]
    fn a_heading_that_never_comes_round_fails() {
        // Turning only to π/2.
        let truth: Vec<TruthSample> = turning(0.0).into_iter().take(251).collect();
        let moved = travel_until_facing(&truth, 0, (-1000.0, 0.0), 0.35);
        assert_eq!(moved, None);
        let a = judge(3, moved, 5.0, 0.35);
        assert!(!a.passed && a.measured == "the heading never came round");
        assert!(a.name.starts_with("stimulus 3:") && a.name.contains("0.35 rad"));
    }
}
