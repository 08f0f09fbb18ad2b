//! `arrival`: the servos an order moves reach their destinations in the order's time, within a
//! tolerance, and together (within a spread).
use run_format::report::ms_to_ns;
use run_format::report::{Arrival, Assertion, OrderArrivals};

use super::{Measured, ServoSample};
use crate::spec::Scenario;

/// The assertions of the arrival expectation on `stimulus` (one per servo it moves that the
/// rig times, and the spread), and the arrivals for the report; `None` if the stimulus moves
/// no servo, or none the rig can see.
pub fn judge(
    scenario: &Scenario,
    m: &Measured<'_>,
    stimulus: usize,
    position_tolerance: u16,
    tolerance_pct: f64,
    spread_ms: f64,
) -> Option<(Vec<Assertion>, OrderArrivals)> {
    let mut assertions = Vec::new();
    let stim = &scenario.stimuli[stimulus];
    let Some(mv) = &stim.move_servos else {
        return None;
    };
    let sent = m.stimuli_sent_ns.get(stimulus).map(|t| t / 1000);
    let mut these = Vec::new();
    for entry in &mv.servos {
        let (id, dest) = (entry[0] as u8, entry[1]);
        if scenario.unobserved_servos.contains(&id) || scenario.untimed_servos.contains(&id) {
            continue;
        }
        // Judged until the next order that moves the same servo.
        let next = scenario
            .stimuli
            .iter()
            .enumerate()
            .skip(stimulus + 1)
            .find(|(_, s)| {
                s.move_servos
                    .as_ref()
                    .is_some_and(|mv| mv.servos.iter().any(|e| e[0] as u8 == id))
            })
            .and_then(|(j, _)| m.stimuli_sent_ns.get(j).map(|t| t / 1000));
        let after_ns = sent.and_then(|t0| {
            arrival_us(m.samples, id, dest, position_tolerance, t0, next).map(|t| (t - t0) * 1000)
        });
        let lo = ms_to_ns(f64::from(mv.time_ms) * (1.0 - tolerance_pct / 100.0));
        let hi = ms_to_ns(f64::from(mv.time_ms) * (1.0 + tolerance_pct / 100.0));
        assertions.push(Assertion::time(
            format!(
                "servo {id} reaches {dest} in {} ms ± {tolerance_pct} %",
                mv.time_ms
            ),
            after_ns.is_some_and(|a| a >= lo && a <= hi),
            after_ns,
            &[lo, hi],
            m.clock.clock(),
        ));
        these.push(Arrival {
            id,
            destination: dest,
            after_ns,
        });
    }
    if these.is_empty() {
        // Every servo of the order is out of the rig's sight (a warning said so).
        return None;
    }
    let times: Vec<u64> = these.iter().filter_map(|a| a.after_ns).collect();
    let spread = (times.len() == these.len() && !times.is_empty()).then(|| {
        times.iter().copied().max().unwrap_or(0) - times.iter().copied().min().unwrap_or(0)
    });
    let spread_ns = ms_to_ns(spread_ms);
    assertions.push(Assertion::time(
        format!("stimulus {stimulus}: servos arrive within {spread_ms} ms of each other"),
        spread.is_some_and(|s| s <= spread_ns),
        spread,
        &[spread_ns],
        m.clock.clock(),
    ));
    Some((
        assertions,
        OrderArrivals {
            stimulus,
            servos: these,
        },
    ))
}

/// When servo `id` came to rest within `tol` of `dest`, at or after `from_us` and before
/// `until_us` (the next order that moves it, if any): the time of its last movement in that
/// window (samples are recorded on change), if its position at the window's end is within
/// `tol`. A later order moving the same servo elsewhere does not undo this one's arrival.
///
/// "Came to rest" rather than "first within tolerance": a servo enters a ±5 band earlier the
/// faster it moves (16 ms early for an AX-12 at 315 units/s), which would bias the arrival
/// spread of servos moving at different speeds.
fn arrival_us(
    samples: &[ServoSample],
    id: u8,
    dest: u16,
    tol: u16,
    from_us: u64,
    until_us: Option<u64>,
) -> Option<u64> {
    let mut mine = samples
        .iter()
        .filter(|s| s.id == id && until_us.is_none_or(|u| s.t_us < u));
    let before = mine.clone().rfind(|s| s.t_us < from_us);
    match mine.rfind(|s| s.t_us >= from_us) {
        Some(last) => (last.position.abs_diff(dest) <= tol).then_some(last.t_us),
        // It did not move: arrived at once if it was already there.
        None => before
            .filter(|b| b.position.abs_diff(dest) <= tol)
            .map(|_| from_us),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::report::{check, Report};
    use crate::spec::Expectation;

    #[test]
    fn arrival_is_when_the_servo_comes_to_rest_within_tolerance() {
        let s = |t_us, position| ServoSample {
            t_us,
            id: 7,
            position,
        };
        let samples = [s(0, 100), s(500, 300), s(1_000, 498), s(1_500, 500)];
        assert_eq!(arrival_us(&samples, 7, 500, 5, 0, None), Some(1_500));
        assert_eq!(arrival_us(&samples, 7, 500, 0, 0, None), Some(1_500));
        assert_eq!(arrival_us(&samples, 7, 502, 5, 0, None), Some(1_500));
        assert_eq!(
            arrival_us(&samples, 7, 900, 5, 0, None),
            None,
            "rests elsewhere"
        );
        assert_eq!(
            arrival_us(&samples, 8, 500, 5, 0, None),
            None,
            "no such servo"
        );
        // Already there before the order and not moving: arrived at once.
        assert_eq!(arrival_us(&samples, 7, 500, 5, 2_000, None), Some(2_000));
        assert_eq!(arrival_us(&samples, 7, 100, 5, 2_000, None), None);
    }

    /// Two orders move the same servo: the first is judged until the second, not on the
    /// servo's final position (it used to report "arrived after never").
    #[test]
    fn an_order_is_judged_until_the_next_order_that_moves_the_servo() {
        let s = |t_us, position| ServoSample {
            t_us,
            id: 10,
            position,
        };
        // Order 1 at 0 to 500, there at 817 ms; order 2 at 2 s to 900, there at 3 s.
        let samples = [
            s(0, 100),
            s(400_000, 300),
            s(817_000, 500),
            s(2_500_000, 700),
            s(3_000_000, 900),
        ];
        assert_eq!(
            arrival_us(&samples, 10, 500, 5, 0, Some(2_000_000)),
            Some(817_000)
        );
        assert_eq!(
            arrival_us(&samples, 10, 500, 5, 0, None),
            None,
            "the old judgement"
        );
        assert_eq!(
            arrival_us(&samples, 10, 900, 5, 2_000_000, None),
            Some(3_000_000)
        );
    }

    /// A servo the rig cannot see (a bench board's PWM output) is not judged: neither its
    /// arrival nor the spread, nor its stillness; the servos it sees still are.
    #[test]
    fn unobserved_servos_are_left_out_of_the_judgement() {
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../../specs/servo-move-seed.toml");
        let mut spec = Scenario::parse(&std::fs::read_to_string(&path).unwrap(), &path).unwrap();
        // Servo 17 and 38 arrive at 1 s; 12 never moves (nobody saw its pulses).
        let s = |t_us, id, position| ServoSample { t_us, id, position };
        let samples = [s(1_300_000, 17, 512), s(1_300_000, 38, 125)];
        let initial = [(10, 15000), (12, 15000), (17, 200), (36, 300), (38, 800)];
        let measured = |_| Measured {
            samples: &samples,
            initial: &initial,
            stimuli_sent_ns: &[300_000_000],
            ..Measured::nothing()
        };
        spec.expectations.retain(|e| {
            matches!(
                e,
                Expectation::Arrival { .. } | Expectation::OthersStill { .. }
            )
        });
        let judged = check(&spec, measured(()));
        let names = |r: &Report| -> Vec<(String, bool)> {
            r.assertions
                .iter()
                .map(|a| (a.name.clone(), a.passed))
                .collect()
        };
        assert!(
            names(&judged).contains(&("servo 12 reaches 12546 in 1000 ms ± 5 %".into(), false)),
            "{:?}",
            names(&judged)
        );
        spec.untimed_servos = vec![12];
        let rehearsal = names(&check(&spec, measured(())));
        assert!(
            rehearsal
                .iter()
                .all(|(name, _)| !name.contains("servo 12 reaches")),
            "{rehearsal:?}"
        );
        assert!(
            rehearsal.contains(&("servo 10 does not move".into(), true)),
            "{rehearsal:?}"
        );
        spec.unobserved_servos = vec![10, 12];
        let bench = check(&spec, measured(()));
        let n = names(&bench);
        assert!(
            n.iter()
                .all(|(name, _)| !name.contains("servo 12") && !name.contains("servo 10")),
            "{n:?}"
        );
        assert!(n.iter().all(|(_, passed)| *passed), "{n:?}");
        assert!(n
            .iter()
            .any(|(name, _)| name == "servo 17 reaches 512 in 1000 ms ± 5 %"));
        assert!(n
            .iter()
            .any(|(name, _)| name.starts_with("stimulus 0: servos arrive within")));
        assert!(n.iter().any(|(name, _)| name == "servo 36 does not move"));
    }
}
