//! Checking a run against its expectations (each kind by its judge: [`crate::judge`]), into
//! `report.json`.
use crate::judge;
use crate::spec::{Expectation, Scenario};

pub use run_format::report::{
    Arrival, Assertion, BusHealth, ClockFigures, Fate, Line as LineInfo, OrderArrivals,
};
pub use run_format::stats::Latency;
use run_format::Clock;
pub use run_format::Report;

pub use crate::judge::{Measured, ServoSample};

/// Checks every expectation of `scenario` against `m`.
pub fn check(scenario: &Scenario, m: Measured<'_>) -> Report {
    let mut assertions = Vec::new();
    let mut arrivals = Vec::new();
    for exp in &scenario.expectations {
        match exp {
            Expectation::Arrival {
                stimulus,
                position_tolerance,
                tolerance_pct,
                spread_ms,
            } => {
                if let Some((a, order)) = judge::arrival::judge(
                    scenario,
                    &m,
                    *stimulus,
                    *position_tolerance,
                    *tolerance_pct,
                    *spread_ms,
                ) {
                    assertions.extend(a);
                    arrivals.push(order);
                }
            }
            Expectation::OthersStill { position_tolerance } => {
                assertions.extend(judge::still::judge(scenario, &m, *position_tolerance));
            }
            Expectation::NoBusErrors => assertions.extend(judge::bus::judge(&m.bus)),
            Expectation::Polled { node, max_gap_ms } => {
                assertions.push(judge::polled::judge(&m, node, *max_gap_ms));
            }
            // Judged with the chassis's ground truth (run/motion.rs).
            Expectation::Motion { .. }
            | Expectation::Blocked { .. }
            | Expectation::TurnsInPlace { .. }
            | Expectation::Refused { .. } => {}
            // Judged by the referee (results: the match plant, the IA's log).
            Expectation::Match { .. } => {}
            Expectation::Latency { node, max_us } => {
                assertions.push(judge::latency::judge(&m, node, *max_us));
            }
            Expectation::Estop {
                max_us,
                reported_within_ms,
            } => assertions.extend(judge::power::estop(&m, *max_us, *reported_within_ms)),
            Expectation::Battery { tolerance_mv } => {
                assertions.push(judge::power::battery(&m, *tolerance_mv));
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
        r#match: None,
    }
}

/// The summary people read (the terminal's, and the top of `report.html`): the one wording of
/// [`rig_reports::summary`].
pub fn summary(report: &Report) -> String {
    rig_reports::summary::summarise(report).text()
}
