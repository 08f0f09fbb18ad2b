//! `rig run SPEC --out DIR`: run one scenario and check it.
use std::path::PathBuf;
use std::process::ExitCode;

use rig_scenario::{RunOptions, Scenario};

use crate::firmware_dir::firmware_dir;

/// Arguments of `rig run`.
#[derive(clap::Args)]
pub struct RunArgs {
    /// The scenario file (e.g. specs/servo-move-seed.toml).
    pub spec: PathBuf,
    /// Directory for the trace, logs and report.json (default: runs/<scenario>).
    #[arg(long)]
    pub out: Option<PathBuf>,
}

pub fn run(args: RunArgs) -> Result<ExitCode, String> {
    let scenario = Scenario::load(&args.spec).map_err(|e| e.to_string())?;
    let out_dir = args
        .out
        .unwrap_or_else(|| PathBuf::from("runs").join(&scenario.name));
    let opts = RunOptions {
        out_dir: out_dir.clone(),
        firmware_dir: firmware_dir(),
        progress: true,
    };
    let report = rig_scenario::run(&scenario, &opts).map_err(|e| e.to_string())?;
    print!("{}", rig_scenario::report::summary(&report));
    println!("run directory: {}", out_dir.display());
    Ok(if report.passed {
        ExitCode::SUCCESS
    } else {
        ExitCode::FAILURE
    })
}
