//! `rig replay RUN_DIR --as ia --out DIR`: play the IA's side of a recorded bus trace (a QEMU
//! run, a bench run, a `rig record` capture) against firmware, in QEMU or on the bench, and
//! compare the boards' answers with the recorded ones, question by question: content, and
//! latency on the clock of each.
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::Arc;

use rig_bench::bench_file::BenchFile;
use rig_scenario::replay::{self, Script};
use rig_scenario::spec::NodeSpec;
use rig_scenario::Scenario;

use crate::run_cmd::{once, Tuning};
use crate::stop::StopFlag;

/// The side of the recording to play.
#[derive(Clone, Copy, Debug, clap::ValueEnum)]
pub enum Side {
    /// The frames the IA sent (address 0x00): the boards answer them again.
    Ia,
}

/// Arguments of `rig replay`.
#[derive(clap::Args)]
pub struct ReplayArgs {
    /// The recorded run directory (from `rig run`, `rig run --bench` or `rig record`), or
    /// its trace.jsonl.
    pub trace: PathBuf,
    /// Which side of the recording to play.
    #[arg(long = "as", value_enum)]
    pub side: Side,
    /// Directory for the replay's own run (trace, report) and replay.json.
    #[arg(long)]
    pub out: PathBuf,
    /// The scenario naming the boards and the plant (default: the recording's scenario.toml).
    #[arg(long)]
    pub spec: Option<PathBuf>,
    /// Replay against the boards this bench file places, on the host clock.
    #[arg(long, value_name = "BENCH.toml")]
    pub bench: Option<PathBuf>,
    /// Fail when an answer's latency changes by more than this many µs (default: report the
    /// changes, fail only on different answers).
    #[arg(long)]
    pub max_latency_change_us: Option<f64>,
}

/// A recording on the host clock starts when the capture did: its first frame goes out this
/// long into the replay, once the boards have booted.
const HOST_START_NS: u64 = 50_000_000;

pub fn run(args: ReplayArgs) -> Result<ExitCode, String> {
    let Side::Ia = args.side;
    let dir = if args.trace.is_dir() {
        args.trace.clone()
    } else {
        args.trace
            .parent()
            .map_or_else(|| PathBuf::from("."), Path::to_path_buf)
    };
    if same_dir(&dir, &args.out) {
        return Err(format!(
            "--out {} is the recording's own directory: the replay would overwrite it; choose another",
            args.out.display()
        ));
    }
    let spec = args
        .spec
        .clone()
        .unwrap_or_else(|| dir.join("scenario.toml"));
    if !spec.exists() {
        return Err(format!(
            "{} has no scenario.toml (a `rig record` capture has no topology): give --spec SPEC naming the boards and servos",
            dir.display()
        ));
    }
    let scenario = Scenario::load(&spec).map_err(|e| e.to_string())?;
    if !scenario
        .nodes
        .iter()
        .any(|n| matches!(n, NodeSpec::EmulatedIa { .. }))
    {
        return Err(format!(
            "{}: the scenario has no emulated-ia node to play the recording's IA side (its IA is a board): give --spec with an `emulated-ia` node",
            spec.display()
        ));
    }
    let mut script = Script::from_run_dir(&dir, HOST_START_NS).map_err(|e| e.to_string())?;
    // The replay is judged by its answers, not by the spec's expectations and stimuli (the
    // recorded frames carry the orders).
    let mut scenario = scenario;
    scenario.expectations.clear();
    scenario.stimuli.clear();
    scenario.duration_ms = script.last_ns() / 1_000_000 + 1;
    let bench = match &args.bench {
        Some(path) => Some(BenchFile::load(path).map_err(|e| e.to_string())?),
        None => None,
    };
    if let Some(bench) = &bench {
        // The adapters' round trip: a question waits that long for its recorded answer.
        script.answer_wait_ns = bench.bus.answer_timeout_ms * 1_000_000;
    }
    eprintln!(
        "rig replay: playing {} frames of the IA from {} ({} clock)",
        script.frames.len(),
        dir.display(),
        script.clock
    );
    let stop = StopFlag::install()?;
    let report = once(
        &scenario,
        &args.out,
        &stop,
        &Tuning {
            bench: bench.as_ref(),
            replay: Some(Arc::new(script.clone())),
            ..Tuning::default()
        },
    )?;
    let recorded = replay::frames_of(&dir).map_err(|e| e.to_string())?;
    let replayed = replay::frames_of(&args.out).map_err(|e| e.to_string())?;
    let comparison = replay::compare(&recorded, script.clock, &replayed, report.clock.clock());
    let json = serde_json::to_string_pretty(&comparison).expect("the comparison serialises");
    let file = args.out.join("replay.json");
    std::fs::write(&file, json).map_err(|e| format!("writing {}: {e}", file.display()))?;
    print!("{}", comparison.summary());
    println!(
        "replay run directory: {} (replay.json, report.html)",
        args.out.display()
    );
    let change_us = comparison.max_latency_change_ns.map(|ns| ns as f64 / 1e3);
    let latency_ok = match (args.max_latency_change_us, change_us) {
        (Some(limit), Some(change)) if change.abs() > limit => {
            println!(
                "latency changed by {change:+.3} µs, more than --max-latency-change-us {limit}"
            );
            false
        }
        _ => true,
    };
    Ok(
        if comparison.same_answers() && latency_ok && !stop.is_set() {
            ExitCode::SUCCESS
        } else {
            ExitCode::FAILURE
        },
    )
}

fn same_dir(a: &Path, b: &Path) -> bool {
    match (a.canonicalize(), b.canonicalize()) {
        (Ok(a), Ok(b)) => a == b,
        _ => false,
    }
}
