//! report.html
use std::path::{Path, PathBuf};

use crate::{Error, RunDir};

/// Renders.
pub fn render(run_dir: &Path) -> Result<String, Error> {
    let run = RunDir::load(run_dir)?;
    Ok(run.report.scenario)
}

/// Writes.
pub fn write(run_dir: &Path) -> Result<PathBuf, Error> {
    let path = run_dir.join("report.html");
    std::fs::write(&path, render(run_dir)?).map_err(|source| Error::Write {
        path: path.clone(),
        source,
    })?;
    Ok(path)
}
