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

/// Bus health read off the wire, as a logic analyser on the bus would count it, whoever the
/// master is (the emulated IA's own record is only a cross-check: see [`cross_check`]). Polls
/// are the master's `Poll` frames (decoded from their bytes) from `since_ns` on; a question is answered when its
/// answer starts within `window_ns` of its end (the master's answer timeout, when the rig knows
/// it); a timeout is an unanswered question to a board of `boards` after the master's
/// discovery: from `since_ns` (the scenario's time zero, when the rig knows it), else once that
/// board has answered (before, it may still be booting); a board of `boards` that never
/// answered is absent. Questions to other addresses (the master scanning) are neither.
fn wire_health(
    frames: &[TraceFrame],
    master: &str,
    boards: &[u8],
    window_ns: Option<u64>,
    since_ns: Option<u64>,
) -> BusHealth {
    let questions = exchange::questions(frames, master);
    let mut seen = std::collections::BTreeSet::new();
    let mut timeouts: BTreeMap<u8, usize> = BTreeMap::new();
    for q in &questions {
        let answered = q.answer.is_some_and(|a| {
            let latency = frames[a].start_ns - frames[q.index].end_ns;
            window_ns.is_none_or(|w| latency <= w)
        });
        let discovered = match since_ns {
            Some(t0) => frames[q.index].start_ns >= t0,
            None => seen.contains(&q.dst),
        };
        if answered {
            seen.insert(q.dst);
        } else if boards.contains(&q.dst) && discovered {
            *timeouts.entry(q.dst).or_insert(0) += 1;
        }
    }
    let is_poll = |f: &TraceFrame| {
        bus_protocol::Frame::decode(&f.bytes)
            .is_ok_and(|d| matches!(d.message, bus_protocol::Message::Poll(_)))
    };
    BusHealth {
        frames: frames.iter().filter(|f| !f.error).count(),
        decode_errors: frames.iter().filter(|f| f.error).count(),
        collisions: 0,
        timeouts: timeouts.values().sum(),
        timeouts_by_address: timeouts,
        polls: questions
            .iter()
            .map(|q| &frames[q.index])
            .filter(|f| since_ns.is_none_or(|t0| f.start_ns >= t0) && is_poll(f))
            .count(),
        absent: boards
            .iter()
            .copied()
            .filter(|b| !seen.contains(b))
            .collect(),
        discovery_ns: None,
    }
}

/// Where the emulated IA's own count (its record) disagrees with the wire's: a warning each
/// (the wire's figures are the report's).
fn cross_check(wire: &BusHealth, ia: &crate::ia::IaRecord) -> Vec<String> {
    let mut out = Vec::new();
    let mut say = |what: &str, wire: String, ia: String| {
        if wire != ia {
            out.push(format!(
                "bus health: the wire shows {what} {wire}, the emulated IA counted {ia} (the report gives the wire's)"
            ));
        }
    };
    say("polls", wire.polls.to_string(), ia.polls.len().to_string());
    say(
        "answer timeouts",
        wire.timeouts.to_string(),
        ia.timeouts.len().to_string(),
    );
    let mut absent = ia.absent.clone();
    absent.sort_unstable();
    say(
        "boards absent",
        format!("{:?}", wire.absent),
        format!("{absent:?}"),
    );
    out
}

/// Answer latencies (ns, guest clock) from a board's `latency q_end=<µs> a_start=<µs>` lines:
/// the board's own figure, a cross-check (taken from the lines' fields, as the reports take
/// them from `logs/<node>.jsonl`).
pub fn firmware_latency(logs: &[LogLine]) -> Vec<u64> {
    let entries: Vec<run_format::log::Entry> = logs.iter().map(log_entry).collect();
    run_format::log::guest_latencies(&entries)
}

/// A log line as `logs/<node>.jsonl` holds it.
pub fn log_entry(line: &LogLine) -> run_format::log::Entry {
    use rig_qemu::LineSource;
    run_format::log::Entry {
        host_ns: line.host_us * 1000,
        guest_ns: line.guest_us.map(|us| us * 1000),
        level: line.level.map(|l| l.as_str().to_string()),
        source: match line.source {
            LineSource::Firmware => "firmware",
            LineSource::Qemu => "qemu",
            LineSource::Malformed => "malformed",
            LineSource::Rig => "rig",
        }
        .to_string(),
        message: line.message.clone(),
        fields: line.fields.iter().cloned().collect(),
    }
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
    // The boards the master is expected to talk to: the emulated IA's poll list, else every
    // other QEMU board of the spec.
    let (boards_polled, window_ns) = scenario
        .nodes
        .iter()
        .find_map(|n| match n {
            NodeSpec::EmulatedIa {
                poll,
                answer_timeout_ms,
                ..
            } => Some((poll.clone(), Some(answer_timeout_ms * 1_000_000))),
            _ => None,
        })
        .unwrap_or_else(|| {
            let qemu = scenario.nodes.iter().filter_map(|n| match n {
                NodeSpec::Qemu { name, address, .. } if *name != master => Some(*address),
                _ => None,
            });
            (qemu.collect(), None)
        });
    let health = BusHealth {
        collisions: bus.hub.stats().collisions,
        discovery_ns: ia.t0_ns,
        ..wire_health(&tr.frames, &master, &boards_polled, window_ns, ia.t0_ns)
    };
    let health_warnings = if emulated.is_some() && opts.replay.is_none() {
        cross_check(&health, &ia)
    } else {
        Vec::new()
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
    report.warnings.extend(health_warnings);
    for b in &boards {
        let Some(logs) = &b.logs else { continue };
        let booted = logs.iter().any(|l| l.tag() == "boot");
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
        let entries: Vec<run_format::log::Entry> = logs.iter().map(log_entry).collect();
        run_format::jsonl::write(&out(&format!("logs/{}.jsonl", b.name)), &entries)
            .map_err(output)?;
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
            bytes: Vec::new(),
            latency_ns: None,
        }
    }

    #[test]
    fn with_a_qemu_master_health_is_read_off_the_wire() {
        let poll = |dst: u8, t: u64| {
            let mut f = frame("ia", 0, dst, t, t + 90);
            let poll = bus_protocol::Frame::new(
                bus_protocol::Address::IA,
                bus_protocol::Address::new(dst).unwrap(),
                bus_protocol::instructions::Poll { budget: 8 },
            );
            f.bytes = poll.to_bytes().unwrap().to_vec();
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
        let h = wire_health(&frames, "ia", &[1, 3, 16], None, None);
        assert_eq!(h.polls, 6);
        assert_eq!(h.timeouts, 1);
        assert_eq!(h.timeouts_by_address, BTreeMap::from([(1, 1)]));
        assert_eq!(h.absent, vec![16], "the power board never answered");
        assert_eq!(h.frames, 9);
    }

    #[test]
    fn an_answer_past_the_masters_window_is_a_timeout_and_a_disagreeing_ia_is_named() {
        let frames = [
            frame("ia", 0, 1, 0, 90),
            frame("mf1", 1, 0, 110, 190),
            // (µs) Answered 600 µs after the question: within a 1 ms window, not a 500 µs one.
            frame("ia", 0, 1, 1_000, 1_090),
            frame("mf1", 1, 0, 1_690, 1_770),
        ];
        assert_eq!(
            wire_health(&frames, "ia", &[1], Some(1_000_000), None).timeouts,
            0
        );
        let h = wire_health(&frames, "ia", &[1], Some(500_000), None);
        assert_eq!(h.timeouts, 1);
        assert_eq!(h.polls, 0, "neither question is a Poll");
        // After a known time zero, a board that never answered times out on every question.
        let silent = [frame("ia", 0, 5, 0, 90), frame("ia", 0, 5, 1_000, 1_090)];
        let h5 = wire_health(&silent, "ia", &[5], Some(1_000_000), Some(500_000));
        assert_eq!((h5.timeouts, h5.absent.clone()), (1, vec![5]), "{h5:?}");
        let ia = crate::ia::IaRecord {
            absent: vec![1],
            ..Default::default()
        };
        let w = cross_check(&h, &ia);
        assert_eq!(w.len(), 2, "{w:?}");
        assert!(
            w[0].contains("answer timeouts 1, the emulated IA counted 0"),
            "{w:?}"
        );
        assert!(
            w[1].contains("boards absent [], the emulated IA counted [1]"),
            "{w:?}"
        );
    }
}
