//! Checking a run against its expectations, and `report.json`.
use serde::Serialize;

use crate::spec::{Expectation, Scenario};
use crate::trace::TraceFrame;

/// One sampled servo position of the plant.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct ServoSample {
    /// Run time, µs.
    pub t_us: u64,
    /// Global servo ID.
    pub id: u8,
    /// Position in the servo's destination units.
    pub position: u16,
}

pub use run_format::report::{
    Arrival, Assertion, BusHealth, ClockFigures, Fate, Line as LineInfo, OrderArrivals,
};
pub use run_format::stats::Latency;
use run_format::Clock;
pub use run_format::Report;

/// What the runner measured, for checking.
pub struct Measured<'a> {
    /// Sampled servo positions, in time order.
    pub samples: &'a [ServoSample],
    /// Initial position of every servo of the plant.
    pub initial: &'a [(u8, u16)],
    /// When each stimulus went on the wire, ns.
    pub stimuli_sent_ns: &'a [u64],
    /// Decoded frames.
    pub frames: &'a [TraceFrame],
    /// Bus health.
    pub bus: BusHealth,
    /// Latency samples per node measured on the wire (the run's clock), ns.
    pub latency: std::collections::BTreeMap<String, Vec<u64>>,
    /// Latency samples per node the boards measured themselves (guest clock), ns.
    pub firmware_latency: std::collections::BTreeMap<String, Vec<u64>>,
    /// The clock's figures.
    pub clock: ClockFigures,
    /// The lines.
    pub lines: Vec<LineInfo>,
    /// Boards that left early.
    pub faults: std::collections::BTreeMap<String, Fate>,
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

/// Checks every expectation of `scenario` against `m`.
pub fn check(scenario: &Scenario, m: Measured<'_>) -> Report {
    let mut assertions = Vec::new();
    let mut arrivals = Vec::new();
    let moved_ids = scenario.moved_servos();
    for exp in &scenario.expectations {
        match exp {
            Expectation::Arrival {
                stimulus,
                position_tolerance,
                tolerance_pct,
                spread_ms,
            } => {
                let stim = &scenario.stimuli[*stimulus];
                let Some(mv) = &stim.move_servos else {
                    continue;
                };
                let sent = m.stimuli_sent_ns.get(*stimulus).map(|t| t / 1000);
                let mut these = Vec::new();
                for entry in &mv.servos {
                    let (id, dest) = (entry[0] as u8, entry[1]);
                    if scenario.unobserved_servos.contains(&id)
                        || scenario.untimed_servos.contains(&id)
                    {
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
                        arrival_us(m.samples, id, dest, *position_tolerance, t0, next)
                            .map(|t| (t - t0) * 1000)
                    });
                    let after_ms = after_ns.map(run_format::clock::ms);
                    let lo = f64::from(mv.time_ms) * (1.0 - tolerance_pct / 100.0);
                    let hi = f64::from(mv.time_ms) * (1.0 + tolerance_pct / 100.0);
                    assertions.push(Assertion {
                        name: format!(
                            "servo {id} reaches {dest} in {} ms ± {tolerance_pct} %",
                            mv.time_ms
                        ),
                        passed: after_ms.is_some_and(|a| a >= lo && a <= hi),
                        measured: after_ms.map_or(serde_json::Value::Null, |a| a.into()),
                        limit: serde_json::json!([lo, hi]),
                        unit: "ms".into(),
                    });
                    these.push(Arrival {
                        id,
                        destination: dest,
                        after_ns,
                    });
                }
                if these.is_empty() {
                    // Every servo of the order is out of the rig's sight (a warning said so).
                    continue;
                }
                let times: Vec<f64> = these
                    .iter()
                    .filter_map(|a| a.after_ns.map(run_format::clock::ms))
                    .collect();
                let spread = (times.len() == these.len() && !times.is_empty()).then(|| {
                    times.iter().copied().fold(f64::MIN, f64::max)
                        - times.iter().copied().fold(f64::MAX, f64::min)
                });
                assertions.push(Assertion {
                    name: format!(
                        "stimulus {stimulus}: servos arrive within {spread_ms} ms of each other"
                    ),
                    passed: spread.is_some_and(|s| s <= *spread_ms),
                    measured: spread.map_or(serde_json::Value::Null, |s| s.into()),
                    limit: (*spread_ms).into(),
                    unit: "ms".into(),
                });
                arrivals.push(OrderArrivals {
                    stimulus: *stimulus,
                    servos: these,
                });
            }
            Expectation::OthersStill { position_tolerance } => {
                let judged =
                    |id: &u8| !moved_ids.contains(id) && !scenario.unobserved_servos.contains(id);
                for &(id, initial) in m.initial.iter().filter(|(id, _)| judged(id)) {
                    let worst = m
                        .samples
                        .iter()
                        .filter(|s| s.id == id)
                        .map(|s| s.position.abs_diff(initial))
                        .max()
                        .unwrap_or(0);
                    assertions.push(Assertion {
                        name: format!("servo {id} does not move"),
                        passed: worst <= *position_tolerance,
                        measured: worst.into(),
                        limit: (*position_tolerance).into(),
                        unit: position_unit(scenario, id).into(),
                    });
                }
            }
            Expectation::NoBusErrors => {
                let b = &m.bus;
                for (what, n) in [
                    ("decode errors", b.decode_errors as u64),
                    ("collisions", b.collisions),
                    ("answer timeouts", b.timeouts as u64),
                ] {
                    assertions.push(Assertion {
                        name: format!("no {what} on the bus"),
                        passed: n == 0,
                        measured: n.into(),
                        limit: 0.into(),
                        unit: String::new(),
                    });
                }
            }
            Expectation::Polled { node, max_gap_ms } => {
                let starts: Vec<u64> = m
                    .frames
                    .iter()
                    .filter(|f| &f.node == node && f.latency_ns.is_some())
                    .map(|f| f.start_ns)
                    .collect();
                let end_ns = m.clock.run_ns;
                let gap_ms = starts.first().map(|_| {
                    let gap = starts
                        .windows(2)
                        .map(|w| w[1] - w[0])
                        .chain(starts.last().map(|&l| end_ns.saturating_sub(l)))
                        .max()
                        .unwrap_or(0);
                    run_format::clock::ms(gap)
                });
                assertions.push(Assertion {
                    name: format!(
                        "{node}: answers the bus master with no gap over {max_gap_ms} ms until the end ({} answers)",
                        starts.len()
                    ),
                    passed: gap_ms.is_some_and(|g| g <= *max_gap_ms),
                    measured: gap_ms.map_or(serde_json::Value::Null, |g| g.into()),
                    limit: (*max_gap_ms).into(),
                    unit: "ms".into(),
                });
            }
            // Judged with the chassis's ground truth (run/motion.rs).
            Expectation::Motion { .. }
            | Expectation::Blocked { .. }
            | Expectation::TurnsInPlace { .. }
            | Expectation::Refused { .. } => {}
            Expectation::Latency { node, max_us } => {
                let stats = m
                    .latency
                    .get(node)
                    .cloned()
                    .and_then(|v| Latency::of(m.clock.clock(), v));
                let worst_us = |s: &Latency| run_format::clock::us(s.max_ns);
                assertions.push(Assertion {
                    name: format!(
                        "{node}: answer latency < {max_us} µs ({}, on the wire)",
                        m.clock.clock()
                    ),
                    passed: stats.as_ref().is_some_and(|s| worst_us(s) < *max_us),
                    measured: stats
                        .as_ref()
                        .map_or(serde_json::Value::Null, |s| worst_us(s).into()),
                    limit: (*max_us).into(),
                    unit: "µs".into(),
                });
            }
        }
    }
    let stats = |clock, all: std::collections::BTreeMap<String, Vec<u64>>| {
        all.into_iter()
            .filter_map(|(node, samples)| Latency::of(clock, samples).map(|l| (node, l)))
            .collect()
    };
    let latency = stats(m.clock.clock(), m.latency);
    let firmware_latency = stats(Clock::Guest, m.firmware_latency);
    Report {
        format_version: run_format::FORMAT_VERSION,
        scenario: scenario.name.clone(),
        passed: assertions.iter().all(|a| a.passed),
        interrupted: false,
        assertions,
        latency,
        firmware_latency,
        bus: m.bus,
        arrivals,
        clock: m.clock,
        lines: m.lines,
        faults: m.faults,
        warnings: scenario.warnings.clone(),
        motion: None,
    }
}

/// The unit of servo `id`'s positions.
fn position_unit(scenario: &Scenario, id: u8) -> &'static str {
    match scenario.servos.iter().find(|s| s.id == id).map(|s| s.kind) {
        Some(crate::spec::ServoKind::Pwm) => "steps of 0.1 µs",
        Some(crate::spec::ServoKind::Ax12) => "AX-12 steps",
        None => "",
    }
}

/// The summary people read (the terminal's, and the top of `report.html`): the one wording of
/// [`rig_reports::summary`].
pub fn summary(report: &Report) -> String {
    rig_reports::summary::summarise(report).text()
}

#[cfg(test)]
mod tests {
    use super::*;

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
            frames: &[],
            bus: BusHealth::default(),
            latency: Default::default(),
            firmware_latency: Default::default(),
            clock: Default::default(),
            lines: Vec::new(),
            faults: Default::default(),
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
