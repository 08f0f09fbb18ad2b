//! Writing the run directory: every file of a finished run.
use std::path::Path;

use super::logs::log_entry;
use super::Finished;
use crate::report::Report;
use crate::run::error::RunError;
use crate::run::options::RunOptions;
use crate::run::world::World;
use crate::spec::Scenario;
use crate::trace::{self, TraceByte, TraceFrame};

/// The motion run's files: (`trajectory.csv`, `odometry.csv`, `trajectory.svg`).
pub(super) type MotionFiles = (String, String, String);

/// Writes `trace.jsonl`, `frames.jsonl`, `golden.txt`, `servos.csv`, `logs/`, the motion
/// files, `scenario.toml` and, last, `report.json` into `opts.out_dir` (only the last for a
/// passing run with `RunOptions::only_report_when_passed`).
pub(super) fn write(
    opts: &RunOptions,
    scenario: &Scenario,
    world: &World,
    frames: &[TraceFrame],
    boards: &[Finished],
    motion: Option<&MotionFiles>,
    report: &Report,
) -> Result<(), RunError> {
    let out = |name: &str| opts.out_dir.join(name);
    if opts.only_report_when_passed && report.passed {
        return run_format::dir::write_report(&opts.out_dir, report).map_err(output);
    }
    if let Some((truth, odometry, svg)) = motion {
        write_file(&out("trajectory.csv"), truth)?;
        write_file(&out("odometry.csv"), odometry)?;
        write_file(&out("trajectory.svg"), svg)?;
    }
    run_format::jsonl::write(&out(run_format::TRACE), &all_bytes(world)).map_err(output)?;
    run_format::jsonl::write(&out(run_format::FRAMES), frames).map_err(output)?;
    write_file(&out("golden.txt"), &trace::golden(frames))?;
    let mut csv = String::from("t_us,id,position\n");
    for s in &world.samples {
        csv.push_str(&format!("{},{},{}\n", s.t_us, s.id, s.position));
    }
    write_file(&out("servos.csv"), &csv)?;
    for b in boards {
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
    run_format::dir::write_report(&opts.out_dir, report).map_err(output)
}

/// Every byte of every line, in wire-end order (a tie: the lines' order).
fn all_bytes(world: &World) -> Vec<TraceByte> {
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
    bytes.into_iter().map(|(_, _, b)| b).collect()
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
