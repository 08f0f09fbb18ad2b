//! `rig report DIR [--junit FILE]`: rebuild a run directory's `bus.vcd` and `report.html` from
//! its files (and optionally JUnit XML).
use std::path::PathBuf;
use std::process::ExitCode;

/// Arguments of `rig report`.
#[derive(clap::Args)]
pub struct ReportArgs {
    /// The run directory (as written by `rig run --out DIR`).
    pub dir: PathBuf,
    /// Also write JUnit XML (one test case per expectation) to this file.
    #[arg(long)]
    pub junit: Option<PathBuf>,
}

pub fn run(args: ReportArgs) -> Result<ExitCode, String> {
    let written = rig_reports::write_all(&args.dir).map_err(|e| e.to_string())?;
    println!("{}", written.vcd.display());
    println!("{}", written.html.display());
    if let Some(file) = &args.junit {
        rig_reports::junit::write(&[&args.dir], file).map_err(|e| e.to_string())?;
        println!("{}", file.display());
    }
    Ok(ExitCode::SUCCESS)
}
