//! Phase 4: stop the boards, decode what crossed the lines, measure latency on the wire,
//! check the expectations and write the run directory.
use std::collections::BTreeMap;
use std::path::Path;
use std::time::Duration;

use bus_protocol::Address;
use rig_qemu::LogLine;

use run_format::exchange;
use run_format::Clock;

use super::lockstep_loop::{ClockFigures, Fate};
use super::setup::Setup;
use super::{RunError, RunOptions};
use crate::report::{self, BusHealth, LineInfo, Measured, Report};
use crate::spec::{NodeSpec, Scenario};
use crate::trace::{self, TraceByte, TraceFrame};

/// Bus health read off the wire, for a run whose master is a QEMU board (no emulated IA
/// keeps a record): polls are the master's `Poll` frames; a timeout is an unanswered
/// question to a board of the topology once that board has answered (before, it may still be
/// booting: the master's discovery); a board that never answered is absent. Questions to
/// addresses where the topology has no board (the master scanning) are neither.
fn wire_health(frames: &[TraceFrame], master: &str, boards: &[u8]) -> BusHealth {
    let questions = exchange::questions(frames, master);
    let mut seen = std::collections::BTreeSet::new();
    let mut timeouts: BTreeMap<u8, usize> = BTreeMap::new();
    for q in &questions {
        let (dst, answered) = (q.dst, q.answer.is_some());
        if answered {
            seen.insert(dst);
        } else if boards.contains(&dst) && seen.contains(&dst) {
            *timeouts.entry(dst).or_insert(0) += 1;
        }
    }
    BusHealth {
        frames: frames.iter().filter(|f| !f.error).count(),
        decode_errors: frames.iter().filter(|f| f.error).count(),
        collisions: 0,
        timeouts: timeouts.values().sum(),
        timeouts_by_address: timeouts,
        polls: questions
            .iter()
            .filter(|q| frames[q.index].text.starts_with("Poll"))
            .count(),
        absent: boards
            .iter()
            .copied()
            .filter(|b| !seen.contains(b))
            .collect(),
        discovery_ns: None,
    }
}

/// Answer latencies (ns, guest clock) from a board's `latency q_end=<µs> a_start=<µs>` lines:
/// the board's own figure, a cross-check (parsed as the reports parse a log file).
pub fn firmware_latency(logs: &[LogLine]) -> Vec<u64> {
    let messages: Vec<String> = logs.iter().map(|l| l.message.clone()).collect();
    rig_reports::run_dir::guest_latencies(&messages)
}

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
    let out = |name: &str| opts.out_dir.join(name);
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
    let bus = &world.wires[0];
    let char_ns = bus.hub.chars_time_ns(1);
    let mut tr = trace::decode(&bus.events, &bus.names, char_ns);
    // The bus master: the emulated IA, else a QEMU board at the IA's address.
    let emulated = scenario.nodes.iter().find_map(|n| match n {
        NodeSpec::EmulatedIa { name, .. } => Some(name.clone()),
        _ => None,
    });
    let master = emulated
        .clone()
        .or_else(|| {
            scenario.nodes.iter().find_map(|n| match n {
                NodeSpec::Qemu { name, address, .. } if *address == Address::IA.raw() => {
                    Some(name.clone())
                }
                _ => None,
            })
        })
        .unwrap_or_default();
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

    // Every byte of every line, in wire-end order.
    let mut bytes: Vec<(u64, usize, TraceByte)> = Vec::new();
    for (w, wire) in world.wires.iter().enumerate() {
        for e in &wire.events {
            bytes.push((
                e.end_ns,
                w,
                TraceByte {
                    wire: wire.name.clone(),
                    node: wire.names[e.node.0 as usize].clone(),
                    byte: e.byte,
                    line: e.line,
                    start_ns: e.start_ns,
                    end_ns: e.end_ns,
                    collided: e.flags.collided(),
                },
            ));
        }
    }
    bytes.sort_by_key(|b| (b.0, b.1));
    let bytes: Vec<TraceByte> = bytes.into_iter().map(|(_, _, b)| b).collect();

    let ia = setup
        .record
        .lock()
        .unwrap_or_else(|e| e.into_inner())
        .clone();
    let health = if emulated.is_some() {
        BusHealth {
            frames: tr.frames.iter().filter(|f| !f.error).count(),
            decode_errors: tr.frames.iter().filter(|f| f.error).count(),
            collisions: bus.hub.stats().collisions,
            timeouts: ia.timeouts.len(),
            timeouts_by_address: ia.timeouts.iter().fold(BTreeMap::new(), |mut m, (a, _)| {
                *m.entry(*a).or_insert(0) += 1;
                m
            }),
            polls: ia.polls.len(),
            absent: ia.absent.clone(),
            discovery_ns: ia.t0_ns,
        }
    } else {
        let boards: Vec<u8> = scenario
            .nodes
            .iter()
            .filter_map(|n| match n {
                NodeSpec::Qemu { name, address, .. } if *name != master => Some(*address),
                _ => None,
            })
            .collect();
        BusHealth {
            collisions: bus.hub.stats().collisions,
            ..wire_health(&tr.frames, &master, &boards)
        }
    };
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
        },
    );
    for b in &boards {
        let Some(logs) = &b.logs else { continue };
        let booted = logs.iter().any(|l| l.message.starts_with("boot "));
        if !booted {
            report.assertions.push(report::Assertion {
                name: format!("{}: booted (logged its boot line)", b.name),
                passed: false,
                measured: logs
                    .iter()
                    .map(|l| l.message.clone())
                    .collect::<Vec<_>>()
                    .join(" | ")
                    .into(),
                limit: "a `boot ...` line".into(),
                unit: String::new(),
            });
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
    if interrupted {
        report.interrupted = true;
        report.passed = false;
    }
    if let Some((truth, odometry, svg)) = &motion_files {
        write_file(&out("trajectory.csv"), truth)?;
        write_file(&out("odometry.csv"), odometry)?;
        write_file(&out("trajectory.svg"), svg)?;
    }
    run_format::jsonl::write(&out(run_format::TRACE), &bytes).map_err(output)?;
    run_format::jsonl::write(&out(run_format::FRAMES), &tr.frames).map_err(output)?;
    write_file(&out("golden.txt"), &trace::golden(&tr.frames))?;
    let mut csv = String::from("t_us,id,position\n");
    for s in &world.samples {
        csv.push_str(&format!("{},{},{}\n", s.t_us, s.id, s.position));
    }
    write_file(&out("servos.csv"), &csv)?;
    for b in &boards {
        let Some(logs) = &b.logs else { continue };
        let text: String = logs.iter().map(|l| format!("{l}\n")).collect();
        write_file(&out(&format!("logs/{}.log", b.name)), &text)?;
    }
    if !scenario.source.is_empty() {
        write_file(&out("scenario.toml"), &scenario.source)?;
    }
    run_format::dir::write_report(&opts.out_dir, &report).map_err(output)?;
    Ok(report)
}

/// The judge's motion figures as `report.json` holds them (whole ns).
fn motion_figures(f: &super::MotionFigures) -> run_format::motion::Motion {
    let ns = |ms: f64| (ms * 1e6).round() as u64;
    run_format::motion::Motion {
        legs: f
            .legs
            .iter()
            .map(|l| run_format::motion::Leg {
                stimulus: l.stimulus,
                target: l.target.clone(),
                time_ns: l.time_ms.map(ns),
                board_time_ns: l.board_time_ms.map(ns),
                theoretical_ns: ns(l.theoretical_ms),
                final_error: l.final_error,
                overshoot_mm: l.overshoot_mm,
                truth_vs_odometry_mm: l.truth_vs_odometry_mm,
            })
            .collect(),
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

/// A run-format file that could not be written.
fn output(e: run_format::FormatError) -> RunError {
    match e {
        run_format::FormatError::Write { path, source } => RunError::Output { path, source },
        other => RunError::Output {
            path: other.path().to_path_buf(),
            source: std::io::Error::other(other.to_string()),
        },
    }
}

fn write_file(path: &Path, text: &str) -> Result<(), RunError> {
    std::fs::write(path, text).map_err(|source| RunError::Output {
        path: path.to_path_buf(),
        source,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn frame(node: &str, src: u8, dst: u8, start_us: u64, end_us: u64) -> TraceFrame {
        TraceFrame {
            wire: "bus".into(),
            node: node.into(),
            start_ns: start_us * 1000,
            end_ns: end_us * 1000,
            src: Some(src),
            dst: Some(dst),
            text: String::new(),
            error: false,
            latency_ns: None,
        }
    }

    #[test]
    fn with_a_qemu_master_health_is_read_off_the_wire() {
        let poll = |dst: u8, t: u64| {
            let mut f = frame("ia", 0, dst, t, t + 90);
            f.text = "Poll budget=8".into();
            f
        };
        let frames = [
            // Board 1 not up yet: not a timeout. An empty address (7): not one either.
            poll(1, 0),
            poll(7, 1_200),
            poll(1, 2_400),
            frame("mf1", 1, 0, 2_510, 2_590),
            poll(3, 2_700),
            frame("mf3", 3, 0, 2_810, 2_890),
            // Board 1 up, then silent: a timeout.
            poll(1, 12_400),
            poll(3, 13_600),
            frame("mf3", 3, 0, 13_710, 13_790),
        ];
        let h = wire_health(&frames, "ia", &[1, 3, 16]);
        assert_eq!(h.polls, 6);
        assert_eq!(h.timeouts, 1);
        assert_eq!(h.timeouts_by_address, BTreeMap::from([(1, 1)]));
        assert_eq!(h.absent, vec![16], "the power board never answered");
        assert_eq!(h.frames, 9);
    }
}
