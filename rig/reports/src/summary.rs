//! A run's summary for people: one set of sentences, printed by `rig run` and `rig demo` and
//! shown at the top of `report.html`, so the terminal and the report say the same things with
//! the same names. Durations are in ms, latencies in µs, and every figure names its clock.
use std::fmt::Write as _;

use crate::junit::{show_f64, show_value};
use run_format::clock::{ms, s as secs, us};
use run_format::Clock;

use crate::run_dir::{Assertion, Fate, Latency, Report};

/// One titled group of sentences (`Bus`, `Answer latency`, ...).
#[derive(Debug, Clone, PartialEq)]
pub struct Section {
    /// Its title, as the terminal and the report print it.
    pub title: String,
    /// One sentence per line.
    pub lines: Vec<String>,
}

/// The whole summary of a run.
#[derive(Debug, Clone, PartialEq)]
pub struct Summary {
    /// `servo-move-seed: PASSED, 11 of 11 expectations held`.
    pub headline: String,
    /// The sections, in print order.
    pub sections: Vec<Section>,
}

/// Title of the expectations section (the report shows it as its table).
pub const EXPECTATIONS: &str = "Expectations";
/// Title of the arrivals section, on the run's `clock` ([`clock_word`]).
pub fn arrivals_title(clock: &str) -> String {
    format!("Servo arrivals (ms after the order went on the wire, {clock})")
}
/// Title of the latency section.
pub const LATENCY: &str = "Answer latency (question end to answer start, µs)";
/// Title of the bus section.
pub const BUS: &str = "Bus";
/// Title of the clock section.
pub const CLOCK: &str = "Clock";
/// Title of the warnings section.
pub const WARNINGS: &str = "Warnings";
/// Title of the match's section (a `[match]` scenario).
pub const MATCH: &str = "Match (the referee, from the ground truth and the pins)";
/// Title of the faults section.
pub const FAULTS: &str = "Boards that left the run";

/// What latency figures measured on the wire are called, on the run's `clock`.
pub fn wire_latency(clock: &str) -> String {
    format!("on the wire ({clock})")
}

/// The run's clock as figures name it: `virtual clock` (the lockstep), `host clock` (the
/// bench, recordings).
pub fn clock_word(r: &Report) -> String {
    r.clock.clock().to_string()
}
/// What latency figures a board measured itself are called.
pub const OWN_LATENCY: &str = "by its own timer (guest clock)";

/// `PASSED`, `FAILED` or `INTERRUPTED`.
pub fn verdict(r: &Report) -> &'static str {
    if r.interrupted {
        "INTERRUPTED"
    } else if r.passed {
        "PASSED"
    } else {
        "FAILED"
    }
}

/// `value unit`: `1001.526 ms`, `none` when nothing was measured.
fn with_unit(v: &serde_json::Value, unit: &str) -> String {
    let shown = show_value(v);
    if unit.is_empty() || v.is_null() {
        shown
    } else {
        format!("{shown} {unit}")
    }
}

/// `v` of assertion `a` as people read it: a time (whole ns) in µs or ms, the rest as it is.
fn shown(a: &Assertion, v: &serde_json::Value) -> String {
    let Some((unit, per)) = a.time_scale() else {
        return with_unit(v, &a.unit);
    };
    fn scale(v: &serde_json::Value, per: f64) -> serde_json::Value {
        match v {
            serde_json::Value::Number(n) => n
                .as_f64()
                .and_then(|f| serde_json::Number::from_f64(f / per))
                .map_or(serde_json::Value::Null, serde_json::Value::Number),
            serde_json::Value::Array(a) => a.iter().map(|x| scale(x, per)).collect(),
            other => other.clone(),
        }
    }
    with_unit(&scale(v, per), unit)
}

/// What was measured, with its unit: `1001.526 ms`, `none`.
pub fn measured_text(a: &Assertion) -> String {
    shown(a, &a.measured)
}

/// The limit, with its unit: `[950, 1050] ms`, `500 µs`.
pub fn limit_text(a: &Assertion) -> String {
    shown(a, &a.limit)
}

/// `held    servo 12 reaches 12546 ...: 1001.526 ms (limit [950, 1050] ms)`.
pub fn assertion_line(a: &Assertion) -> String {
    format!(
        "{:<7} {}: {} (limit {})",
        if a.passed { "held" } else { "FAILED" },
        a.name,
        measured_text(a),
        limit_text(a)
    )
}

/// `201 answers, min 17.6 / median 17.6 / p99 17.6 / max 116.6 µs`.
pub fn latency_figures(l: &Latency) -> String {
    format!(
        "{} answers, min {:.1} / median {:.1} / p99 {:.1} / max {:.1} µs",
        l.count,
        us(l.min_ns),
        us(l.median_ns),
        us(l.p99_ns),
        us(l.max_ns)
    )
}

/// The match's figures, for people.
fn match_lines(m: &run_format::game::Match) -> Vec<String> {
    let at = |t: Option<u64>| t.map_or("never".to_string(), |t| format!("{:.3} s", secs(t)));
    let since = |t: Option<u64>| match (t, m.jack_pulled_ns) {
        (Some(t), Some(j)) => format!("+{:.1} ms", ms(t.saturating_sub(j))),
        _ => "never".to_string(),
    };
    let mut lines = vec![
        format!(
            "score {} ({}); the IA's own: {}",
            m.score,
            m.rules,
            m.ia_score.map_or("not logged".into(), |s| s.to_string())
        ),
        format!(
            "jack pulled at {}; started {}; left the start zone {}; ended {} ({}{}); stopped moving at {}",
            at(m.jack_pulled_ns),
            since(m.started_ns),
            since(m.left_start_zone_ns),
            since(m.ended_ns),
            m.end_reason.as_deref().unwrap_or("not ended"),
            if m.ended_on_fault { ", fault" } else { "" },
            at(m.stopped_at_ns)
        ),
        format!(
            "{} contacts with an opponent; closest {}",
            m.contacts.len(),
            m.closest_mm
                .map_or("–".into(), |d| format!("{d:.0} mm (centres)"))
        ),
    ];
    let scored: Vec<String> = m
        .elements
        .iter()
        .filter(|e| e.points > 0)
        .map(|e| format!("{} {}", e.name, e.points))
        .collect();
    if !scored.is_empty() {
        lines.push(format!("scored: {}", scored.join(", ")));
    }
    if let Some(c) = &m.ia_cpu {
        lines.push(format!(
            "the IA image's strategy ticks (its own count, guest clock): {} ticks, worst {:.0} µs, busiest second {:.2} % of the CPU, mean {:.2} %",
            c.ticks,
            us(c.worst_tick_ns),
            c.busiest_share_pct,
            c.mean_share_pct
        ));
    }
    lines
}

/// The summary of `r`.
pub fn summarise(r: &Report) -> Summary {
    let held = r.assertions.iter().filter(|a| a.passed).count();
    let headline = format!(
        "{}: {}, {held} of {} expectations held",
        r.scenario,
        verdict(r),
        r.assertions.len()
    );
    let mut sections = Vec::new();
    let clock = clock_word(r);
    let mut push = |title: &str, lines: Vec<String>| {
        if !lines.is_empty() {
            sections.push(Section {
                title: title.to_string(),
                lines,
            });
        }
    };

    push(WARNINGS, r.warnings.clone());
    push(
        EXPECTATIONS,
        r.assertions.iter().map(assertion_line).collect(),
    );
    push(
        &arrivals_title(&clock),
        r.arrivals
            .iter()
            .flat_map(|order| {
                let stimulus = format!("stimulus {}: ", order.stimulus);
                order.servos.iter().map(move |a| {
                    let when = a.after_ns.map_or("did not arrive".to_string(), |t| {
                        format!("arrived after {:.1} ms", ms(t))
                    });
                    format!("{stimulus}servo {} -> {} {when}", a.id, a.destination)
                })
            })
            .collect(),
    );
    if let Some(m) = &r.r#match {
        push(MATCH, match_lines(m));
    }
    let mut nodes: Vec<&String> = r.latency.keys().collect();
    nodes.extend(
        r.firmware_latency
            .keys()
            .filter(|n| !r.latency.contains_key(*n)),
    );
    let mut latency = Vec::new();
    for node in nodes {
        if let Some(l) = r.latency.get(node) {
            latency.push(format!(
                "{node} {}: {}",
                wire_latency(&clock),
                latency_figures(l)
            ));
        }
        if let Some(l) = r.firmware_latency.get(node) {
            latency.push(format!("{node} {OWN_LATENCY}: {}", latency_figures(l)));
        }
    }
    push(LATENCY, latency);

    let b = &r.bus;
    let mut bus = vec![format!(
        "{} frames, {} polls, {} answer timeouts, {} decode errors, {} collisions",
        b.frames, b.polls, b.timeouts, b.decode_errors, b.collisions
    )];
    if let Some(ns) = b.discovery_ns {
        bus.push(format!(
            "discovery took {:.1} ms ({clock}): the scenario's time zero",
            ms(ns)
        ));
    }
    if !b.absent.is_empty() {
        bus.push(format!(
            "boards absent (never answered the bus master): {:?}",
            b.absent
        ));
    }
    push(BUS, bus);

    let c = &r.clock;
    if c.clock() == Clock::Host {
        // The bench, a recording: the boards' clocks cannot be stopped; the rig stamps what
        // it reads when it reads it.
        let mut line =
            "the host clock for the lines and the plant; each board keeps its own".to_string();
        if c.run_ns > 0 {
            let _ = write!(line, ": {:.1} ms of run time", ms(c.run_ns));
        }
        let mut lines = vec![line];
        for (board, b) in &c.board_clocks {
            lines.push(format!(
                "{board}'s own clock against the host's: {:.3} s vs {:.3} s ({:+.1} %)",
                secs(b.board_ns),
                secs(b.host_ns),
                b.drift_pct
            ));
        }
        push(CLOCK, lines);
    } else {
        let mut line = format!("one {clock} for the boards, the lines and the plant");
        let mut details = Vec::new();
        if let Some(ns) = c.resolution_ns {
            details.push(format!("{ns} ns resolution"));
        }
        if let Some(ns) = c.quantum_ns {
            details.push(format!("{} µs quantum", show_f64(us(ns))));
        }
        if let Some(ns) = c.delivery_error_max_ns {
            details.push(format!("worst byte delivery error {ns} ns"));
        }
        if !details.is_empty() {
            let _ = write!(line, " ({})", details.join(", "));
        }
        if c.wall_ns > 0 {
            let _ = write!(
                line,
                ": {:.1} ms of virtual time in {:.1} ms of host time, {:.2}x real time",
                ms(c.run_ns),
                ms(c.wall_ns),
                c.real_time_factor
            );
        }
        let mut lines = vec![line];
        if c.naps > 0 {
            lines.push(format!(
                "the QEMU boards slept in wfi {} times ({:.1} s of their time), left parked through {} barriers",
                c.naps,
                secs(c.slept_ns),
                c.skipped
            ));
        }
        if c.host_cpu_ns > 0 {
            lines.push(format!(
                "host CPU: {:.1} CPU-s, {:.2} per second of run time (the rig and its QEMU boards)",
                secs(c.host_cpu_ns),
                c.host_cpu_per_run_s
            ));
        }
        if c.clock_slips > 0 {
            lines.push(format!(
                "TIMING FAULT: {} times a board's plugin found QEMU's clock apart from its own after a sleep, or a UART without room for the bytes due to it",
                c.clock_slips
            ));
        }
        if c.unread_injections > 0 {
            lines.push(format!(
                "TIMING FAULT: {} times QEMU had not read the bytes injected into a board within 200 ms (wall time): they reached its UART late (the host too loaded?)",
                c.unread_injections
            ));
        }
        push(CLOCK, lines);
    }

    push(
        FAULTS,
        r.faults
            .iter()
            .map(|(node, fate)| format!("{node}: {}", fate_text(fate, &clock)))
            .collect(),
    );
    Summary { headline, sections }
}

/// `died at 120.0 ms (virtual clock): status signal 9`, from a `faults` entry.
fn fate_text(fate: &Fate, clock: &str) -> String {
    let at = format!(" at {:.1} ms ({clock})", ms(fate.at_ns()));
    match fate {
        Fate::Died { status, .. } => format!("died{at}: status {status}"),
        Fate::Disconnected { line, reason, .. } => {
            format!("disconnected{at}: line {line}, reason {reason}")
        }
        Fate::Stuck { waited_ns, .. } => {
            format!(
                "stuck{at}: waited {} s (wall time)",
                show_f64(secs(*waited_ns))
            )
        }
    }
}

impl Summary {
    /// The summary as the terminal prints it: the headline, then each section's title and its
    /// lines, indented.
    pub fn text(&self) -> String {
        let mut s = format!("{}\n", self.headline);
        for section in &self.sections {
            let _ = writeln!(s, "{}:", section.title);
            for line in &section.lines {
                let _ = writeln!(s, "  {line}");
            }
        }
        s
    }

    /// The section titled `title`, if the run has one.
    pub fn section(&self, title: &str) -> Option<&Section> {
        self.sections.iter().find(|s| s.title == title)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn report(json: serde_json::Value) -> Report {
        serde_json::from_value(json).unwrap()
    }

    #[test]
    fn figures_carry_their_units_and_clocks() {
        let r = report(serde_json::json!({
            "format_version": run_format::FORMAT_VERSION,
            "scenario": "s", "passed": false,
            "assertions": [
                {"name": "servo 12 reaches 12546 in 1000 ms ± 5 %", "passed": false,
                 "measured": null, "limit": [950.0, 1050.0], "unit": "ms"},
                {"name": "mf1: answer latency < 500 µs", "passed": true,
                 "measured": 17.6, "limit": 500.0, "unit": "µs"}
            ],
            "latency": {"mf1": {"clock": "virtual", "count": 3, "min_ns": 17_600,
                                "median_ns": 17_600, "p99_ns": 17_600, "max_ns": 116_560}},
            "firmware_latency": {"mf1": {"clock": "guest", "count": 3, "min_ns": 17_000,
                                         "median_ns": 17_000, "p99_ns": 17_000,
                                         "max_ns": 17_000}},
            "clock": {"clock": "virtual", "resolution_ns": 8, "quantum_ns": 10000,
                      "delivery_error_max_ns": 120, "run_ns": 2_010_500_000,
                      "wall_ns": 6_980_000_000u64, "real_time_factor": 0.288},
            "faults": {"mf3": {"kind": "died", "at_ns": 120_000_000, "status": "signal 9"}},
            "warnings": ["specs/x.toml:3:1: servo 10 ..."]
        }));
        let s = summarise(&r);
        assert_eq!(s.headline, "s: FAILED, 1 of 2 expectations held");
        let exp = &s.section(EXPECTATIONS).unwrap().lines;
        assert_eq!(
            exp[0],
            "FAILED  servo 12 reaches 12546 in 1000 ms ± 5 %: none (limit [950, 1050] ms)"
        );
        assert_eq!(
            exp[1],
            "held    mf1: answer latency < 500 µs: 17.6 µs (limit 500 µs)"
        );
        let lat = &s.section(LATENCY).unwrap().lines;
        assert_eq!(
            lat[0],
            "mf1 on the wire (virtual clock): 3 answers, min 17.6 / median 17.6 / p99 17.6 / max 116.6 µs"
        );
        assert_eq!(
            lat[1],
            "mf1 by its own timer (guest clock): 3 answers, min 17.0 / median 17.0 / p99 17.0 / max 17.0 µs"
        );
        let clock = &s.section(CLOCK).unwrap().lines[0];
        assert!(
            clock.contains("10 µs quantum")
                && clock.contains("2010.5 ms of virtual time in 6980.0 ms of host time"),
            "{clock}"
        );
        assert_eq!(
            s.section(FAULTS).unwrap().lines,
            ["mf3: died at 120.0 ms (virtual clock): status signal 9"]
        );
        assert_eq!(s.sections[0].title, WARNINGS, "warnings come first");
        let text = s.text();
        assert!(text.starts_with("s: FAILED"), "{text}");
        assert!(
            text.contains("\nBus:\n  0 frames, 0 polls, 0 answer timeouts"),
            "{text}"
        );
    }

    #[test]
    fn a_report_without_figures_has_only_the_headline_and_bus() {
        let r = report(serde_json::json!({
            "format_version": run_format::FORMAT_VERSION,
            "scenario": "s", "passed": true, "clock": {}
        }));
        let s = summarise(&r);
        assert_eq!(s.headline, "s: PASSED, 0 of 0 expectations held");
        let titles: Vec<&str> = s.sections.iter().map(|s| s.title.as_str()).collect();
        assert_eq!(titles, [BUS, CLOCK]);
        assert_eq!(
            s.section(CLOCK).unwrap().lines,
            ["one virtual clock for the boards, the lines and the plant"]
        );
    }

    #[test]
    fn sleeps_cpu_and_timing_faults_are_told() {
        let r = report(serde_json::json!({
            "format_version": run_format::FORMAT_VERSION,
            "scenario": "s", "passed": true,
            "clock": {"clock": "virtual", "run_ns": 2_000_000_000u64, "naps": 14_313,
                      "slept_ns": 3_904_846_208u64, "skipped": 8_228,
                      "host_cpu_ns": 2_440_000_000u64, "host_cpu_per_run_s": 1.22,
                      "clock_slips": 2, "unread_injections": 1}
        }));
        let s = summarise(&r);
        let lines = &s.section(CLOCK).unwrap().lines;
        assert_eq!(
            lines[1],
            "the QEMU boards slept in wfi 14313 times (3.9 s of their time), left parked through 8228 barriers"
        );
        assert_eq!(
            lines[2],
            "host CPU: 2.4 CPU-s, 1.22 per second of run time (the rig and its QEMU boards)"
        );
        assert!(
            lines[3].starts_with("TIMING FAULT: 2 times"),
            "{}",
            lines[3]
        );
        assert!(
            lines[4].starts_with("TIMING FAULT: 1 times QEMU had not read"),
            "{}",
            lines[4]
        );
    }
}
