//! Phase 4: stop the boards, decode what crossed the lines, measure latency on the wire,
//! check the expectations and write the run directory.
use std::collections::BTreeMap;
use std::io::Write;
use std::path::Path;
use std::time::Duration;

use bus_protocol::Address;
use rig_qemu::LogLine;

use super::lockstep_loop::{ClockFigures, Fate};
use super::setup::Setup;
use super::{RunError, RunOptions};
use crate::report::{self, BusHealth, LineInfo, Measured, Report};
use crate::spec::{NodeSpec, Scenario};
use crate::trace::{self, TraceByte, TraceFrame};

/// Answer latency on the wire, for every frame that answers a question: from the end of the
/// question's last stop bit to the start of the answer's first start bit. A question is a
/// frame from the bus master (`master`) to one board; its answer is the first frame from that
/// board that starts after it and before the master speaks again.
pub fn wire_latency(frames: &[TraceFrame], master: &str) -> Vec<Option<f64>> {
    let mut out = vec![None; frames.len()];
    let mut open: Option<(u8, f64)> = None;
    for (i, f) in frames.iter().enumerate() {
        if f.node == master {
            open = match (f.error, f.dst) {
                (false, Some(d)) if d != Address::BROADCAST.raw() => Some((d, f.end_us)),
                _ => None,
            };
            continue;
        }
        if let (Some((dst, q_end)), false, Some(src)) = (open, f.error, f.src) {
            if src == dst && f.start_us >= q_end {
                // Whole ns: the wire times are ns, the µs floats only carry them.
                out[i] = Some(((f.start_us - q_end) * 1000.0).round() / 1000.0);
                open = None;
            }
        }
    }
    out
}

/// Every question of the bus master (`master`) on the wire, paired as [`wire_latency`]
/// pairs them: (its index in `frames`, its destination, whether it was answered).
pub fn wire_questions(frames: &[TraceFrame], master: &str) -> Vec<(usize, u8, bool)> {
    let mut out: Vec<(usize, u8, bool)> = Vec::new();
    let mut open: Option<usize> = None;
    for (i, f) in frames.iter().enumerate() {
        if f.node == master {
            open = match (f.error, f.dst) {
                (false, Some(d)) if d != Address::BROADCAST.raw() => {
                    out.push((i, d, false));
                    Some(out.len() - 1)
                }
                _ => None,
            };
            continue;
        }
        if let (Some(k), false, Some(src)) = (open, f.error, f.src) {
            let (q, dst, _) = out[k];
            if src == dst && f.start_us >= frames[q].end_us {
                out[k].2 = true;
                open = None;
            }
        }
    }
    out
}

/// Bus health read off the wire, for a run whose master is a QEMU board (no emulated IA
/// keeps a record): polls are the master's `Poll` frames; a timeout is an unanswered
/// question to a board of the topology once that board has answered (before, it may still be
/// booting: the master's discovery); a board that never answered is absent. Questions to
/// addresses where the topology has no board (the master scanning) are neither.
fn wire_health(frames: &[TraceFrame], master: &str, boards: &[u8]) -> BusHealth {
    let questions = wire_questions(frames, master);
    let mut seen = std::collections::BTreeSet::new();
    let mut timeouts: BTreeMap<u8, usize> = BTreeMap::new();
    for &(_, dst, answered) in &questions {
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
            .filter(|(i, _, _)| frames[*i].text.starts_with("Poll"))
            .count(),
        absent: boards
            .iter()
            .copied()
            .filter(|b| !seen.contains(b))
            .collect(),
        discovery_ms: None,
    }
}

/// Answer latencies (µs, guest clock) from a board's `latency q_end=<µs> a_start=<µs>` lines:
/// the board's own figure, a cross-check (parsed as the reports parse a log file).
pub fn firmware_latency(logs: &[LogLine]) -> Vec<f64> {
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

impl Finished {
    /// Stops `qemu` and keeps every log line it still had (after `logs`, those already read).
    pub fn stop_qemu(
        name: String,
        address: u8,
        qemu: &mut rig_qemu::QemuBoard,
        mut logs: Vec<LogLine>,
        fate: Option<Fate>,
    ) -> Finished {
        qemu.stop();
        while let Ok(line) = qemu.logs().recv_timeout(Duration::from_millis(100)) {
            logs.push(line);
        }
        Finished {
            name,
            address,
            logs: Some(logs),
            fate,
        }
    }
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
    if clock.clock == "host" {
        for b in &boards {
            if let Some(c) = b
                .logs
                .as_deref()
                .and_then(super::lockstep_loop::BoardClock::of)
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
    let lat = wire_latency(&tr.frames, &master);
    let mut latency: BTreeMap<String, Vec<f64>> = BTreeMap::new();
    for (f, l) in tr.frames.iter_mut().zip(lat) {
        f.latency_us = l;
        if let Some(l) = l {
            latency.entry(f.node.clone()).or_default().push(l);
        }
    }
    let firmware: BTreeMap<String, Vec<f64>> = boards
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
                    start_us: e.start_ns as f64 / 1e3,
                    end_us: e.end_ns as f64 / 1e3,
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
            discovery_ms: ia.t0_ns.map(|t| t as f64 / 1e6),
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
    let stimuli_sent_us: Vec<u64> = ia
        .stimuli_sent_ns
        .iter()
        .skip(skip)
        .map(|t| t / 1000)
        .collect();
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
            stimuli_sent_us: &stimuli_sent_us,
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
                unit: "",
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
            &stimuli_sent_us,
            world.now_ns() / 1000,
        );
        report.passed &= m.assertions.iter().all(|a| a.passed);
        report.assertions.extend(m.assertions);
        motion_files = Some((m.truth_csv, m.odometry_csv, m.figures.svg.clone()));
        report.motion = Some(m.figures);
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
    write_jsonl(&out("trace.jsonl"), &bytes)?;
    write_jsonl(&out("frames.jsonl"), &tr.frames)?;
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
    let json = serde_json::to_string_pretty(&report).expect("report serialises");
    write_file(&out("report.json"), &json)?;
    Ok(report)
}

fn write_file(path: &Path, text: &str) -> Result<(), RunError> {
    std::fs::write(path, text).map_err(|source| RunError::Output {
        path: path.to_path_buf(),
        source,
    })
}

fn write_jsonl<T: serde::Serialize>(path: &Path, rows: &[T]) -> Result<(), RunError> {
    let err = |source| RunError::Output {
        path: path.to_path_buf(),
        source,
    };
    let mut f = std::io::BufWriter::new(std::fs::File::create(path).map_err(err)?);
    for row in rows {
        serde_json::to_writer(&mut f, row).map_err(|e| err(e.into()))?;
        f.write_all(b"\n").map_err(err)?;
    }
    f.flush().map_err(err)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn frame(node: &str, src: u8, dst: u8, start_us: f64, end_us: f64) -> TraceFrame {
        TraceFrame {
            node: node.into(),
            start_us,
            end_us,
            src: Some(src),
            dst: Some(dst),
            text: String::new(),
            error: false,
            latency_us: None,
        }
    }

    #[test]
    fn latency_runs_from_the_question_end_to_the_answer_start() {
        let frames = [
            frame("ia", 0, 1, 0.0, 70.0),
            frame("mf1", 1, 0, 89.0, 189.0),
            // A broadcast gets no answer; a board speaking after it is not answering.
            frame("ia", 0, 0xFF, 1000.0, 1100.0),
            frame("mf1", 1, 0, 1200.0, 1300.0),
            // A question nobody answers, then one answered by the wrong board.
            frame("ia", 0, 3, 2000.0, 2070.0),
            frame("ia", 0, 3, 3000.0, 3070.0),
            frame("mf1", 1, 0, 3100.0, 3200.0),
            frame("mf3", 3, 0, 3300.0, 3400.0),
        ];
        let lat = wire_latency(&frames, "ia");
        assert_eq!(lat[1], Some(19.0));
        assert_eq!(lat[3], None);
        assert_eq!(lat[6], None);
        assert_eq!(lat[7], Some(230.0));
        assert_eq!(lat.iter().flatten().count(), 2);
        // The same pairing, seen from the questions.
        assert_eq!(
            wire_questions(&frames, "ia"),
            vec![(0, 1, true), (4, 3, false), (5, 3, true)]
        );
    }

    #[test]
    fn with_a_qemu_master_health_is_read_off_the_wire() {
        let poll = |dst: u8, t: f64| {
            let mut f = frame("ia", 0, dst, t, t + 90.0);
            f.text = "Poll budget=8".into();
            f
        };
        let frames = [
            // Board 1 not up yet: not a timeout. An empty address (7): not one either.
            poll(1, 0.0),
            poll(7, 1_200.0),
            poll(1, 2_400.0),
            frame("mf1", 1, 0, 2_510.0, 2_590.0),
            poll(3, 2_700.0),
            frame("mf3", 3, 0, 2_810.0, 2_890.0),
            // Board 1 up, then silent: a timeout.
            poll(1, 12_400.0),
            poll(3, 13_600.0),
            frame("mf3", 3, 0, 13_710.0, 13_790.0),
        ];
        let h = wire_health(&frames, "ia", &[1, 3, 16]);
        assert_eq!(h.polls, 6);
        assert_eq!(h.timeouts, 1);
        assert_eq!(h.timeouts_by_address, BTreeMap::from([(1, 1)]));
        assert_eq!(h.absent, vec![16], "the power board never answered");
        assert_eq!(h.frames, 9);
    }
}
