//! `rig demo`: the seed scenario end to end, with a short human summary.
//!
//! Two MF boards run the real firmware in QEMU (addresses 1 and 3); the emulated IA polls
//! them and broadcasts the seed's `Move_3_Servos(12, 12546, 0, 17, 512, 200, 38, 125, 300,
//! 1000)`; the rig's servo models move and the run is checked against the spec's expectations.
use std::fmt::Write as _;
use std::path::PathBuf;
use std::process::ExitCode;

use rig_scenario::{Report, Scenario};

use crate::run_cmd::{once, Tuning};
use crate::stop::StopFlag;

/// Arguments of `rig demo`.
#[derive(clap::Args)]
pub struct DemoArgs {
    /// The scenario to show (default: this checkout's specs/servo-move-seed.toml).
    #[arg(long)]
    pub spec: Option<PathBuf>,
    /// Where the run's trace, logs and report go.
    #[arg(long, default_value = "runs/demo")]
    pub out: PathBuf,
}

pub fn run(args: DemoArgs) -> Result<ExitCode, String> {
    let spec = args.spec.unwrap_or_else(|| {
        PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../specs/servo-move-seed.toml")
    });
    let scenario = Scenario::load(&spec).map_err(|e| e.to_string())?;
    let stop = StopFlag::install()?;
    println!("rig demo: {}", scenario.description);
    crate::run_cmd::print_warnings(&scenario);
    let report = once(&scenario, &args.out, &stop, &Tuning::default())?;
    print!("{}", human_summary(&report, &args.out));
    Ok(if report.passed {
        ExitCode::SUCCESS
    } else {
        ExitCode::FAILURE
    })
}

/// The run's summary (the same sentences as the top of `report.html`), then where to look.
fn human_summary(report: &Report, out: &std::path::Path) -> String {
    let mut s = format!("\n{}", rig_scenario::report::summary(report));
    let _ = writeln!(
        s,
        "Run directory: {} (report.html, report.json, bus.vcd, frames.jsonl, trace.jsonl, golden.txt, servos.csv, logs/)",
        out.display()
    );
    if report.motion.is_some() {
        let _ = writeln!(s, "{}", crate::run_cmd::trajectory_line(out));
    }
    let _ = writeln!(
        s,
        "Tip: `rig tap` in another terminal prints the bus live while a scenario runs."
    );
    s
}
