//! Phase 4: stop the boards, decode what crossed the lines, measure latency on the wire,
//! check the expectations and write the run directory: [`health`] (bus health, from the wire),
//! [`logs`] (the boards' logs as data), [`files`] (the run directory).
mod files;
mod health;
mod logs;

use logs::firmware_latency;
use std::collections::BTreeMap;
use std::time::Duration;

use bus_protocol::Address;
use rig_qemu::LogLine;

use run_format::exchange;
use run_format::Clock;

use super::error::RunError;
use super::lockstep_loop::{ClockFigures, Fate};
use super::options::RunOptions;
use super::setup::Setup;
use crate::report::{self, LineInfo, Measured, Report};
use crate::spec::{NodeSpec, Scenario};
use crate::trace;

/// A board once the run is over, whichever backend ran it.
pub(super) struct Finished {
    /// Node name.
    pub name: String,
    /// Its bus address.
    pub address: u8,
    /// Its log, when the rig could read one (QEMU boards, and bench boards it flashed: their
    /// RTT); a board behind an adapter alone keeps its log to itself.
    pub logs: Option<Vec<LogLine>>,
    /// Set when it left the run early.
    pub fate: Option<Fate>,
}

/// Stops `qemu` and keeps every log line it still had (after `logs`, those already read).
pub(super) fn stop_qemu(qemu: &mut rig_qemu::QemuBoard, mut logs: Vec<LogLine>) -> Vec<LogLine> {
    qemu.stop();
    while let Ok(line) = qemu.logs().recv_timeout(Duration::from_millis(100)) {
        logs.push(line);
    }
    logs
}

pub(super) fn finish(
    scenario: &Scenario,
    opts: &RunOptions,
    boards: Vec<Finished>,
    setup: Setup,
    mut clock: ClockFigures,
    interrupted: bool,
) -> Result<Report, RunError> {
    if clock.clock() == Clock::Host {
        for b in &boards {
            if let Some(c) = b
                .logs
                .as_deref()
                .and_then(super::lockstep_loop::board_clock)
            {
                clock.board_clocks.insert(b.name.clone(), c);
            }
        }
    }
    let world = setup.world;
    let ia = setup
        .record
        .lock()
        .unwrap_or_else(|e| e.into_inner())
        .clone();
    let bus = &world.wires[0];
    let mut tr = trace::decode(&bus.events, &bus.names, bus.hub.chars_time_ns(1));
    let master = master(scenario);
    exchange::annotate(&mut tr.frames, &master);
    let mut latency: BTreeMap<String, Vec<u64>> = BTreeMap::new();
    for f in &tr.frames {
        if let Some(l) = f.latency_ns {
            latency.entry(f.node.clone()).or_default().push(l);
        }
    }
    let firmware: BTreeMap<String, Vec<u64>> = boards
        .iter()
        .filter_map(|b| Some((b.name.clone(), firmware_latency(b.logs.as_ref()?))))
        .collect();
    let emulated_ia = scenario
        .nodes
        .iter()
        .any(|n| matches!(n, NodeSpec::EmulatedIa { .. }));
    let (health, health_warnings) = health::of_run(
        scenario,
        &tr.frames,
        &master,
        &ia,
        bus.hub.stats().collisions,
        emulated_ia && opts.replay.is_none(),
    );
    let initial: Vec<(u8, u16)> = scenario.servos.iter().map(|s| (s.id, s.initial)).collect();
    // With a chassis the IA sent a `SetPose` before the spec's stimuli (setup.rs).
    let skip = usize::from(scenario.chassis.is_some());
    let stimuli_sent_ns: Vec<u64> = ia.stimuli_sent_ns.iter().skip(skip).copied().collect();
    let lines = world
        .wires
        .iter()
        .map(|w| LineInfo {
            name: w.name.clone(),
            baud: w.baud,
            chars: w.events.len(),
        })
        .collect();
    let faults = boards
        .iter()
        .filter_map(|b| b.fate.clone().map(|f| (b.name.clone(), f)))
        .collect();
    let truth = world
        .chassis
        .as_ref()
        .map(|c| c.lock().unwrap_or_else(|e| e.into_inner()).truth.clone())
        .unwrap_or_default();
    let power = world
        .power
        .as_ref()
        .map(|p| p.lock().unwrap_or_else(|e| e.into_inner()).record.clone());
    let mut report = report::check(
        scenario,
        Measured {
            samples: &world.samples,
            initial: &initial,
            stimuli_sent_ns: &stimuli_sent_ns,
            frames: &tr.frames,
            bus: health,
            latency,
            firmware_latency: firmware,
            clock,
            lines,
            faults,
            power,
            truth: &truth,
        },
    );
    report.warnings.extend(health_warnings);
    for b in &boards {
        if let Some(a) = b.logs.as_deref().and_then(|logs| unbooted(&b.name, logs)) {
            report.assertions.push(a);
            report.passed = false;
        }
    }
    let mut motion_files = None;
    if let (Some(c), Some(spec)) = (&world.chassis, &scenario.chassis) {
        let chassis = c.lock().unwrap_or_else(|e| e.into_inner());
        let board = boards.iter().find(|b| b.address == spec.board);
        let m = super::motion::judge(
            scenario,
            &chassis,
            &bus.events,
            &bus.names,
            board.map_or("", |b| b.name.as_str()),
            board.and_then(|b| b.logs.as_deref()).unwrap_or_default(),
            &stimuli_sent_ns.iter().map(|t| t / 1000).collect::<Vec<_>>(),
            world.now_ns() / 1000,
        );
        report.passed &= m.assertions.iter().all(|a| a.passed);
        report.assertions.extend(m.assertions);
        motion_files = Some((m.truth_csv, m.odometry_csv, m.figures.svg.clone()));
        report.motion = Some(motion_figures(&m.figures));
    }
    if let (Some(plant), Some(spec)) = (&world.match_plant, &scenario.r#match) {
        let plant = plant.lock().unwrap_or_else(|e| e.into_inner());
        let ia_log = boards
            .iter()
            .find(|b| b.address == Address::IA.raw())
            .and_then(|b| b.logs.as_deref())
            .unwrap_or_default();
        let rules = crate::referee::rules::Rules::default_2015();
        let expect = scenario.expectations.iter().find_map(|e| e.match_expect());
        let (figures, assertions, not_judged) = crate::referee::judge(
            &crate::referee::Input {
                spec,
                rules: &rules,
                truth: &truth,
                servos: &world.samples,
                record: &plant.record,
                ia_log,
                clock: report.clock.clock(),
                run_end_ns: world.now_ns(),
                frames: &tr.frames,
                motion_board: scenario.chassis.as_ref().map_or(1, |c| c.board),
            },
            expect.as_ref(),
        );
        report.warnings.extend(not_judged);
        report.passed &= assertions.iter().all(|a| a.passed);
        report.assertions.extend(assertions);
        if figures.ia_score.is_some_and(|s| s != figures.score) {
            report.warnings.push(format!(
                "the IA scores itself {} points, the referee {} ({}): its strategy table and the rules disagree (see report.json's match.elements)",
                figures.ia_score.unwrap_or(0),
                figures.score,
                figures.rules
            ));
        }
        report.r#match = Some(figures);
    }
    if interrupted {
        report.interrupted = true;
        report.passed = false;
    }
    files::write(
        opts,
        scenario,
        &world,
        &tr.frames,
        &boards,
        motion_files.as_ref(),
        &report,
    )?;
    Ok(report)
}

/// The bus master: the emulated IA, else a QEMU board at the IA's address ("" for none).
fn master(scenario: &Scenario) -> String {
    let emulated = scenario.nodes.iter().find_map(|n| match n {
        NodeSpec::EmulatedIa { name, .. } => Some(name.clone()),
        _ => None,
    });
    emulated
        .or_else(|| {
            // A board at the IA's address (its image in QEMU, or its master native).
            scenario.nodes.iter().find_map(|n| match n.board() {
                Some((name, address, _)) if address == Address::IA.raw() => Some(name.to_string()),
                _ => None,
            })
        })
        .unwrap_or_default()
}

/// A failed assertion for a board whose log has no boot line (it never came up).
fn unbooted(name: &str, logs: &[LogLine]) -> Option<report::Assertion> {
    if logs.iter().any(|l| l.tag() == "boot") {
        return None;
    }
    Some(report::Assertion {
        name: format!("{name}: booted (logged its boot line)"),
        passed: false,
        measured: {
            // The first lines say what it did instead; a long log is cut.
            let mut m = logs
                .iter()
                .take(5)
                .map(|l| l.message.clone())
                .collect::<Vec<_>>()
                .join(" | ");
            if logs.len() > 5 {
                m.push_str(&format!(" | ... ({} lines in all)", logs.len()));
            }
            m.into()
        },
        limit: "a `boot ...` line".into(),
        unit: String::new(),
        clock: None,
    })
}

/// The judge's motion figures as `report.json` holds them (whole ns).
fn motion_figures(f: &super::motion::MotionFigures) -> run_format::motion::Motion {
    let ns = |ms: f64| (ms * 1e6).round() as u64;
    run_format::motion::Motion {
        legs: f.legs.clone(),
        wall_contact_ns: f.wall_contact_ms.map(ns),
        blocked_reported_ns: f.blocked_reported_ms.map(ns),
        encoder_stuck_ns: f.encoder_stuck_ms.map(ns),
        states: f
            .states
            .iter()
            .map(|s| run_format::motion::StateLine {
                t_ns: s.t_us * 1000,
                state: s.state.to_string(),
                x_mm: s.x_mm,
                y_mm: s.y_mm,
                theta_mrad: s.theta_mrad,
            })
            .collect(),
    }
}
