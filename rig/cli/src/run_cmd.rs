//! `rig run SPEC [--out DIR] [--repeat N]`: run one scenario and check it; with `--repeat`,
//! run it N times and check that the byte trace (`trace.jsonl`, every byte with its virtual
//! times) and the decoded frame sequence (the golden trace) repeat exactly.
use std::path::{Path, PathBuf};
use std::process::ExitCode;

use std::io::IsTerminal;
use std::sync::Arc;

use indicatif::{ProgressBar, ProgressStyle};
use rig_bench::bench_file::BenchFile;
use rig_bench::connect::connect;
use rig_scenario::{Observer, Report, RunOptions, RunProgress, Scenario};

use crate::firmware_dir::{firmware_dir, lpc_firmware_dir};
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
    /// Longest step between two barriers, µs of virtual time. Default: one character time
    /// of the fastest line (10 µs at 1 Mbaud), which delivers every byte exactly; a longer
    /// step runs faster and delivers bytes up to one step late (the report gives the worst).
    #[arg(long, value_parser = clap::value_parser!(u64).range(1..=10_000))]
    pub quantum_us: Option<u64>,
    /// Declare a QEMU board stuck when it does not reach the barrier for this many seconds
    /// of wall time (a hung guest or a stalled host); the run goes on without it.
    #[arg(long, default_value_t = 10)]
    pub stuck_after_s: u64,
    /// Write JUnit XML (one test suite per run, one test case per expectation) to this file.
    #[arg(long)]
    pub junit: Option<PathBuf>,
    /// Run on the bench: this file places the spec's boards on serial adapters (or rehearses
    /// them in QEMU behind pseudo-terminals). The run is then on the host clock.
    #[arg(long, value_name = "BENCH.toml", conflicts_with = "quantum_us")]
    pub bench: Option<PathBuf>,
    /// Run this long instead of the spec's `duration_ms` (ms): a short variant of a long
    /// scenario (a match's first seconds; what the run does not reach is not judged, and the
    /// report says so).
    #[arg(long, value_parser = clap::value_parser!(u64).range(1..))]
    pub duration_ms: Option<u64>,
    /// How the QEMU boards idle: `wfi` sleeps as the chips do (the rig's clock follows each
    /// sleep), `poll` spins through idle time instruction by instruction (for comparison).
    #[arg(long, value_enum, default_value_t = IdleArg::Wfi)]
    pub idle: IdleArg,
}

/// `--idle`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum IdleArg {
    /// Sleep in `wfi`.
    Wfi,
    /// Poll.
    Poll,
}

impl From<IdleArg> for rig_scenario::run::Idle {
    fn from(a: IdleArg) -> Self {
        match a {
            IdleArg::Wfi => rig_scenario::run::Idle::Wfi,
            IdleArg::Poll => rig_scenario::run::Idle::Poll,
        }
    }
}

/// What `once` takes from the arguments.
#[derive(Clone)]
pub struct Tuning<'a> {
    /// See [`RunArgs::quantum_us`].
    pub quantum_us: Option<u64>,
    /// See [`RunArgs::stuck_after_s`].
    pub stuck_after_s: u64,
    /// See [`RunArgs::bench`].
    pub bench: Option<&'a BenchFile>,
    /// Frames to play instead of the emulated IA (`rig replay`).
    pub replay: Option<Arc<rig_scenario::replay::Script>>,
    /// See [`RunArgs::idle`].
    pub idle: IdleArg,
}

impl Default for Tuning<'_> {
    fn default() -> Self {
        Tuning {
            quantum_us: None,
            stuck_after_s: 10,
            bench: None,
            replay: None,
            idle: IdleArg::Wfi,
        }
    }
}

pub fn run(args: RunArgs) -> Result<ExitCode, String> {
    let mut scenario = Scenario::load(&args.spec).map_err(|e| e.to_string())?;
    if let Some(ms) = args.duration_ms {
        scenario.duration_ms = ms;
    }
    let stop = StopFlag::install()?;
    let out_dir = args
        .out
        .unwrap_or_else(|| PathBuf::from("runs").join(&scenario.name));
    let bench = match &args.bench {
        Some(path) => {
            let bench = BenchFile::load(path).map_err(|e| e.to_string())?;
            bench.check_against(&scenario).map_err(|e| e.to_string())?;
            Some(bench)
        }
        None => None,
    };
    match &bench {
        Some(bench) => print_warnings(&bench.adapt(&scenario)),
        None => print_warnings(&scenario),
    }
    let tuning = Tuning {
        quantum_us: args.quantum_us,
        stuck_after_s: args.stuck_after_s,
        bench: bench.as_ref(),
        replay: None,
        idle: args.idle,
    };
    let junit = |dirs: &[PathBuf]| -> Result<(), String> {
        if let Some(file) = &args.junit {
            rig_reports::junit::write(dirs, file).map_err(|e| e.to_string())?;
            println!("JUnit XML: {}", file.display());
        }
        Ok(())
    };
    if args.repeat == 1 {
        let report = once(&scenario, &out_dir, &stop, &tuning)?;
        print!("{}", rig_scenario::report::summary(&report));
        println!(
            "run directory: {} (report.html, bus.vcd)",
            out_dir.display()
        );
        if report.motion.is_some() {
            println!("{}", trajectory_line(&out_dir));
        }
        junit(std::slice::from_ref(&out_dir))?;
        return Ok(exit(report.passed));
    }
    let mut dirs = Vec::new();
    let mut goldens: Vec<(String, Vec<u8>)> = Vec::new();
    let mut passed = 0;
    let read = |path: PathBuf| {
        std::fs::read(&path).map_err(|e| format!("reading {}: {e}", path.display()))
    };
    for k in 1..=args.repeat {
        let dir = out_dir.join(format!("run-{k:02}"));
        let report = once(&scenario, &dir, &stop, &tuning)?;
        dirs.push(dir.clone());
        passed += usize::from(report.passed);
        let golden = String::from_utf8_lossy(&read(dir.join("golden.txt"))?).into_owned();
        let bytes = read(dir.join("trace.jsonl"))?;
        let (same_golden, same_bytes) = goldens
            .first()
            .map_or((true, true), |(g, b)| (*g == golden, *b == bytes));
        let verdict = match (same_bytes, same_golden) {
            (true, _) => "byte trace identical to run 1",
            (false, true) => "byte trace DIFFERS from run 1 (the frame sequence is the same)",
            (false, false) => "byte trace and frame sequence DIFFER from run 1",
        };
        println!(
            "run {k}/{}: {}, {verdict} ({:.2}x real time)",
            args.repeat,
            if report.passed { "passed" } else { "FAILED" },
            report.clock.real_time_factor
        );
        if !report.passed {
            print!("{}", rig_scenario::report::summary(&report));
        }
        goldens.push((golden, bytes));
        if stop.is_set() {
            break;
        }
    }
    let identical = goldens.iter().filter(|g| **g == goldens[0]).count();
    println!(
        "{}: {passed}/{} runs passed; byte trace (trace.jsonl) and frame sequence identical in {identical}/{} runs",
        scenario.name,
        goldens.len(),
        goldens.len()
    );
    println!("run directories: {}/run-*", out_dir.display());
    junit(&dirs)?;
    Ok(exit(
        passed == goldens.len() && identical == goldens.len() && !stop.is_set(),
    ))
}

/// What the spec states that cannot hold, before anything boots (also in `report.json`).
pub fn print_warnings(scenario: &Scenario) {
    for w in &scenario.warnings {
        eprintln!("rig run: warning: {w}");
    }
}

/// Runs `scenario` once into `out_dir`.
pub fn once(
    scenario: &Scenario,
    out_dir: &Path,
    stop: &StopFlag,
    tuning: &Tuning,
) -> Result<Report, String> {
    let opts = RunOptions {
        progress: true,
        interrupt: Some(stop.flag()),
        stuck_after: std::time::Duration::from_secs(tuning.stuck_after_s),
        quantum_ns: tuning.quantum_us.map(|us| us * 1000),
        replay: tuning.replay.clone(),
        idle: tuning.idle.into(),
        ..RunOptions::new(out_dir, firmware_dir())
    };
    let bar = progress_bar(scenario.duration_ms);
    let opts = RunOptions {
        observer: bar.clone().map(|bar| {
            Arc::new(move |p: &RunProgress| {
                if p.started {
                    bar.set_message(format!("running, {:.2}x real time", p.real_time_factor));
                    bar.set_position(p.elapsed_ms.min(p.duration_ms));
                } else {
                    bar.set_message("discovering the boards");
                }
            }) as Observer
        }),
        ..opts
    };
    let result = match tuning.bench {
        None => rig_scenario::run(scenario, &opts).map_err(|e| e.to_string()),
        Some(bench) => {
            let scenario = bench.adapt(scenario);
            connect(
                &scenario,
                bench,
                &opts.firmware_dir,
                &lpc_firmware_dir(),
                &mut BenchUi {
                    bars: crate::flash_bars::Bars::new(),
                    quiet: !opts.progress,
                },
            )
            .map_err(|e| e.to_string())
            .and_then(|boards| {
                rig_scenario::run::run_on_host(&scenario, &opts, boards).map_err(|e| e.to_string())
            })
        }
    };
    if let Some(bar) = bar {
        bar.finish_and_clear();
    }
    let report = result?;
    // The reports people read: the bus at bit level for PulseView/sigrok, and one HTML page.
    rig_reports::write_all(out_dir).map_err(|e| e.to_string())?;
    Ok(report)
}

/// What connecting a bench shows: its steps as `rig run:` lines, flashing as bars.
struct BenchUi {
    bars: crate::flash_bars::Bars,
    quiet: bool,
}

impl rig_bench::connect::ConnectUi for BenchUi {
    fn say(&mut self, line: String) {
        if !self.quiet {
            eprintln!("rig run: {line}");
        }
    }

    fn flash_progress(&mut self) -> &mut dyn rig_probe::FlashProgress {
        &mut self.bars
    }
}

/// A progress bar over the scenario's duration, when stderr is a terminal.
fn progress_bar(duration_ms: u64) -> Option<ProgressBar> {
    if !std::io::stderr().is_terminal() {
        return None;
    }
    let bar = ProgressBar::new(duration_ms);
    let style = ProgressStyle::with_template("rig run: {msg:<32} [{bar:30}] {pos}/{len} ms")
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

/// Where a motion run's picture is.
pub fn trajectory_line(out_dir: &std::path::Path) -> String {
    format!(
        "trajectory: {} (table, ground truth, odometry, targets; the points in trajectory.csv and odometry.csv)",
        out_dir.join("trajectory.svg").display()
    )
}
