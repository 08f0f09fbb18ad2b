//! Phase 4: stop the boards, decode what crossed the lines, measure latency on the wire,
//! check the expectations and write the run directory.
use std::collections::BTreeMap;
use std::io::Write;
use std::path::Path;
use std::time::Duration;

use bus_protocol::Address;
use rig_qemu::LogLine;

use super::lockstep_loop::{Board, ClockFigures};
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

/// Answer latencies (µs, guest clock) from a board's `latency q_end=<µs> a_start=<µs>` lines:
/// the board's own figure, a cross-check (parsed as the reports parse a log file).
pub fn firmware_latency(logs: &[LogLine]) -> Vec<f64> {
    let messages: Vec<String> = logs.iter().map(|l| l.message.clone()).collect();
    rig_reports::run_dir::guest_latencies(&messages)
}

pub(super) fn finish(
    scenario: &Scenario,
    opts: &RunOptions,
    mut boards: Vec<Board>,
    setup: Setup,
    clock: ClockFigures,
    interrupted: bool,
) -> Result<Report, RunError> {
    let out = |name: &str| opts.out_dir.join(name);
    // Stop everything, keep every log line.
    for b in &mut boards {
        b.qemu.stop();
        while let Ok(line) = b.qemu.logs().recv_timeout(Duration::from_millis(100)) {
            b.logs.push(line);
        }
    }
    let world = setup.world;
    let bus = &world.wires[0];
    let char_ns = bus.hub.chars_time_ns(1);
    let mut tr = trace::decode(&bus.events, &bus.names, char_ns);
    let master = scenario
        .nodes
        .iter()
        .find_map(|n| match n {
            NodeSpec::EmulatedIa { name, .. } => Some(name.clone()),
            _ => None,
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
        .map(|b| (b.name.clone(), firmware_latency(&b.logs)))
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
    let health = BusHealth {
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
    };
    let initial: Vec<(u8, u16)> = scenario.servos.iter().map(|s| (s.id, s.initial)).collect();
    let stimuli_sent_us: Vec<u64> = ia.stimuli_sent_ns.iter().map(|t| t / 1000).collect();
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
        let booted = b.logs.iter().any(|l| l.message.starts_with("boot "));
        if !booted {
            report.assertions.push(report::Assertion {
                name: format!("{}: booted (logged its boot line)", b.name),
                passed: false,
                measured: b
                    .logs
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
    if interrupted {
        report.interrupted = true;
        report.passed = false;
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
        let text: String = b.logs.iter().map(|l| format!("{l}\n")).collect();
        write_file(&out(&format!("logs/{}.log", b.name)), &text)?;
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
    }
}
