//! # rig-reports: reports of a scenario run, from its run directory alone
//!
//! The scenario runner leaves a run directory (`trace.jsonl`, `frames.jsonl`, `report.json`,
//! `servos.csv`, `logs/<node>.log`; see `rig/scenario/README.md`). This crate reads those files
//! and nothing else, so a report can be rebuilt from any run directory (`rig report DIR`):
//!
//! - [`junit`]: JUnit XML for CI viewers, one test suite per run, one test case per expectation;
//! - [`vcd`]: `bus.vcd`, every wire at bit level, for PulseView and sigrok;
//! - [`html`]: `report.html`, one self-contained page for people;
//! - [`summary`]: the sentences `rig run` prints and `report.html` opens with.
//!
//! [`write_all`] writes `bus.vcd` and `report.html` into a run directory.
pub mod error;
pub mod html;
pub mod junit;
pub mod run_dir;
pub mod summary;
pub mod vcd;

use std::path::{Path, PathBuf};

pub use error::Error;
pub use run_dir::RunDir;

/// What [`write_all`] wrote.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Written {
    /// `run_dir/bus.vcd`.
    pub vcd: PathBuf,
    /// `run_dir/report.html`.
    pub html: PathBuf,
}

/// Writes `bus.vcd` and `report.html` into `run_dir`, from its files: what the runner calls
/// at the end of each run, after `report.json`.
pub fn write_all(run_dir: &Path) -> Result<Written, Error> {
    Ok(Written {
        vcd: vcd::write(run_dir)?,
        html: html::write(run_dir)?,
    })
}
