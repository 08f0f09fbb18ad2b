//! `rig run SPEC [--out DIR] [--repeat N]`: run one scenario and check it; with `--repeat`,
//! run it N times and check that the decoded frame sequence (the golden trace) repeats.
use std::path::{Path, PathBuf};
use std::process::ExitCode;

use std::io::IsTerminal;
use std::sync::Arc;

use indicatif::{ProgressBar, ProgressStyle};
use rig_scenario::{Observer, Report, RunOptions, RunProgress, Scenario};

use crate::firmware_dir::firmware_dir;
use crate::stop::StopFlag;

/// Arguments of `rig run`.
#[derive(clap::Args)]
pub struct RunArgs {
    /// The scenario file (e.g. specs/servo-move-seed.toml).
    pub spec: PathBuf,
    /// Directory for the trace, logs and report.json (default: runs/<scenario>). With
    /// `--repeat`, run K goes to DIR/run-K.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Run the scenario this many times and compare the golden traces.
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u32).range(1..=1000))]
    pub repeat: u32,
    /// Pin each QEMU board to one host CPU (less guest lag, occasional 10-20 ms stalls).
    #[arg(long)]
    pub pin_cpus: bool,
}

pub fn run(args: RunArgs) -> Result<ExitCode, String> {
    let scenario = Scenario::load(&args.spec).map_err(|e| e.to_string())?;
    let stop = StopFlag::install()?;
    let out_dir = args
        .out
        .unwrap_or_else(|| PathBuf::from("runs").join(&scenario.name));
    if args.repeat == 1 {
        let report = once(&scenario, &out_dir, &stop, args.pin_cpus)?;
        print!("{}", rig_scenario::report::summary(&report));
        println!("run directory: {}", out_dir.display());
        return Ok(exit(report.passed));
    }
    let mut goldens: Vec<String> = Vec::new();
    let mut passed = 0;
    for k in 1..=args.repeat {
        let dir = out_dir.join(format!("run-{k:02}"));
        let report = once(&scenario, &dir, &stop, args.pin_cpus)?;
        passed += usize::from(report.passed);
        let golden = std::fs::read_to_string(dir.join("golden.txt"))
            .map_err(|e| format!("reading {}: {e}", dir.join("golden.txt").display()))?;
        let same = goldens.first().is_none_or(|g| *g == golden);
        println!(
            "run {k}/{}: {}, golden trace {}",
            args.repeat,
            if report.passed { "passed" } else { "FAILED" },
            if same {
                "identical to run 1"
            } else {
                "DIFFERS from run 1"
            }
        );
        if !report.passed {
            print!("{}", rig_scenario::report::summary(&report));
        }
        goldens.push(golden);
        if stop.is_set() {
            break;
        }
    }
    let identical = goldens.iter().filter(|g| **g == goldens[0]).count();
    println!(
        "{}: {passed}/{} runs passed; decoded frame sequence identical in {identical}/{} runs",
        scenario.name,
        goldens.len(),
        goldens.len()
    );
    println!("run directories: {}/run-*", out_dir.display());
    Ok(exit(
        passed == goldens.len() && identical == goldens.len() && !stop.is_set(),
    ))
}

/// Runs `scenario` once into `out_dir`.
pub fn once(
    scenario: &Scenario,
    out_dir: &Path,
    stop: &StopFlag,
    pin_cpus: bool,
) -> Result<Report, String> {
    let opts = RunOptions {
        out_dir: out_dir.to_path_buf(),
        firmware_dir: firmware_dir(),
        progress: true,
        interrupt: Some(stop.flag()),
        pin_cpus,
        observer: None,
    };
    let bar = progress_bar(scenario.duration_ms);
    let opts = RunOptions {
        observer: bar.clone().map(|bar| {
            Arc::new(move |p: &RunProgress| {
                if p.started {
                    bar.set_message("running");
                    bar.set_position(p.elapsed_ms.min(p.duration_ms));
                } else {
                    bar.set_message("discovering the boards");
                }
            }) as Observer
        }),
        ..opts
    };
    let result = rig_scenario::run(scenario, &opts).map_err(|e| e.to_string());
    if let Some(bar) = bar {
        bar.finish_and_clear();
    }
    result
}

/// A progress bar over the scenario's duration, when stderr is a terminal.
fn progress_bar(duration_ms: u64) -> Option<ProgressBar> {
    if !std::io::stderr().is_terminal() {
        return None;
    }
    let bar = ProgressBar::new(duration_ms);
    let style = ProgressStyle::with_template("rig run: {msg:<24} [{bar:30}] {pos}/{len} ms")
        .ok()?
        .progress_chars("=> ");
    bar.set_style(style);
    Some(bar)
}

fn exit(ok: bool) -> ExitCode {
    if ok {
        ExitCode::SUCCESS
    } else {
        ExitCode::FAILURE
    }
}
