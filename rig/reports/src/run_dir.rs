//! A run directory's files, as the scenario runner writes them (see `rig/scenario/README.md`):
//! the format files (`report.json`, `trace.jsonl`, `frames.jsonl`) through the one run format
//! (`run-format`, version-checked, a run killed mid-write read up to its last whole line), and
//! the run's other files (`servos.csv`, `logs/`).
use std::collections::BTreeMap;
use std::io::ErrorKind;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

pub use run_format::exchange::{exchanges, Exchange};
pub use run_format::frame::Frame;
pub use run_format::report::{
    Arrival, Assertion, BoardClock, BusHealth, ClockFigures, Fate, Line, OrderArrivals, Report,
    DEFAULT_BAUD,
};
pub use run_format::stats::Latency;
pub use run_format::wire::{WireByte, BUS as BUS_WIRE};

use crate::Error;

/// The baud rate of `wire` in `lines`, else [`DEFAULT_BAUD`].
pub fn baud_of(lines: &[Line], wire: &str) -> u32 {
    lines
        .iter()
        .find(|l| l.name == wire)
        .map_or(DEFAULT_BAUD, |l| l.baud)
}

/// One position sample of `servos.csv`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct ServoSample {
    /// Run time, µs (virtual clock).
    pub t_us: u64,
    /// Global servo ID.
    pub id: u8,
    /// Position in the servo's destination units.
    pub position: u16,
}

/// Everything a run directory holds.
#[derive(Debug, Clone, PartialEq)]
pub struct RunDir {
    /// The directory.
    pub dir: PathBuf,
    /// `report.json`.
    pub report: Report,
    /// `trace.jsonl`, if present.
    pub trace: Option<Vec<WireByte>>,
    /// `frames.jsonl`, if present.
    pub frames: Option<Vec<Frame>>,
    /// The format files the run's writer was killed in the middle of: (file, the line that
    /// was cut and dropped).
    pub truncated: Vec<(&'static str, usize)>,
    /// `servos.csv`, if present.
    pub servos: Option<Vec<ServoSample>>,
    /// `logs/<node>.log` per node (lines, for people), sorted by node.
    pub logs: BTreeMap<String, Vec<String>>,
    /// `logs/<node>.jsonl` per node (the same logs as data: figures come from here).
    pub log_entries: BTreeMap<String, Vec<LogEntry>>,
}

impl RunDir {
    /// Reads `dir`: `report.json` must be there; `trace.jsonl`, `frames.jsonl`, `servos.csv`
    /// and `logs/` may be missing (an interrupted run), but must be well-formed when present.
    pub fn load(dir: &Path) -> Result<RunDir, Error> {
        let files = run_format::RunFiles::read(dir)?;
        let truncated: Vec<(&'static str, usize)> = [
            (
                run_format::TRACE,
                files.trace.as_ref().and_then(|l| l.truncated),
            ),
            (
                run_format::FRAMES,
                files.frames.as_ref().and_then(|l| l.truncated),
            ),
        ]
        .into_iter()
        .filter_map(|(f, t)| Some((f, t?)))
        .collect();
        let mut report = files.report;
        report.warnings.extend(truncation_warnings(&truncated));
        Ok(RunDir {
            dir: dir.to_path_buf(),
            report,
            trace: files.trace.map(|l| l.rows),
            frames: files.frames.map(|l| l.rows),
            truncated,
            servos: optional(read_servos(dir))?,
            logs: read_logs(dir)?,
            log_entries: read_log_entries(dir)?,
        })
    }
}

/// What the reports say about files a killed run left cut short (added to the report's
/// warnings when a run directory is loaded).
fn truncation_warnings(truncated: &[(&'static str, usize)]) -> Vec<String> {
    {
        truncated
            .iter()
            .map(|(file, line)| {
                format!(
                    "{file} was cut short at line {line} (the run was killed while writing it): read up to the last whole line"
                )
            })
            .collect()
    }
}

/// `Ok(None)` for a file that is not there.
fn optional<T>(r: Result<T, Error>) -> Result<Option<T>, Error> {
    match r {
        Ok(v) => Ok(Some(v)),
        Err(Error::Read { source, .. }) if source.kind() == ErrorKind::NotFound => Ok(None),
        Err(e) => Err(e),
    }
}

fn read(path: &Path) -> Result<String, Error> {
    std::fs::read_to_string(path).map_err(|source| Error::Read {
        path: path.to_path_buf(),
        source,
    })
}

/// Reads `dir/report.json` (refusing a format version this rig does not read).
pub fn read_report(dir: &Path) -> Result<Report, Error> {
    Ok(run_format::dir::read_report(dir)?)
}

/// Reads `dir/trace.jsonl` (up to its last whole line).
pub fn read_trace(dir: &Path) -> Result<Vec<WireByte>, Error> {
    Ok(run_format::jsonl::read(&dir.join(run_format::TRACE))?.rows)
}

/// Reads `dir/frames.jsonl` (up to its last whole line).
pub fn read_frames(dir: &Path) -> Result<Vec<Frame>, Error> {
    Ok(run_format::jsonl::read(&dir.join(run_format::FRAMES))?.rows)
}

/// Reads `dir/servos.csv` (header `t_us,id,position`; columns found by name, others ignored).
pub fn read_servos(dir: &Path) -> Result<Vec<ServoSample>, Error> {
    let path = dir.join("servos.csv");
    let text = read(&path)?;
    let mut lines = text
        .lines()
        .enumerate()
        .filter(|(_, l)| !l.trim().is_empty());
    let Some((_, header)) = lines.next() else {
        return Ok(Vec::new());
    };
    let names: Vec<&str> = header.split(',').map(str::trim).collect();
    let column = |name: &str| {
        names
            .iter()
            .position(|n| *n == name)
            .ok_or_else(|| Error::Csv {
                path: path.clone(),
                line: 1,
                message: format!("no `{name}` column (expected the header `t_us,id,position`)"),
            })
    };
    let (t, id, pos) = (column("t_us")?, column("id")?, column("position")?);
    lines
        .map(|(i, l)| {
            let fields: Vec<&str> = l.split(',').map(str::trim).collect();
            let field = |k: usize, name: &'static str| {
                fields.get(k).copied().ok_or_else(|| Error::Csv {
                    path: path.clone(),
                    line: i + 1,
                    message: format!(
                        "{} fields, but the header names `{name}` as column {}",
                        fields.len(),
                        k + 1
                    ),
                })
            };
            let bad = |name: &'static str, value: &str| {
                let value = value.to_string();
                let path = path.clone();
                move |source| Error::CsvField {
                    path,
                    line: i + 1,
                    column: name,
                    value,
                    source,
                }
            };
            let (tv, iv, pv) = (field(t, "t_us")?, field(id, "id")?, field(pos, "position")?);
            Ok(ServoSample {
                t_us: tv.parse().map_err(bad("t_us", tv))?,
                id: iv.parse().map_err(bad("id", iv))?,
                position: pv.parse().map_err(bad("position", pv))?,
            })
        })
        .collect()
}

/// Reads `dir/logs/*.log`, by node name (the file stem); no `logs/` is no logs.
pub fn read_logs(dir: &Path) -> Result<BTreeMap<String, Vec<String>>, Error> {
    each_log(dir, "log", |path| {
        let bytes = std::fs::read(path).map_err(|source| Error::Read {
            path: path.to_path_buf(),
            source,
        })?;
        let text = String::from_utf8_lossy(&bytes);
        Ok(text.lines().map(str::to_string).collect())
    })
}

pub use run_format::log::{guest_latencies, Entry as LogEntry};

/// Reads `dir/logs/*.jsonl` (each board's log as data), by node name (the file stem); no
/// `logs/` is none. A file cut mid-line (a killed run) reads up to its last whole line.
pub fn read_log_entries(dir: &Path) -> Result<BTreeMap<String, Vec<LogEntry>>, Error> {
    each_log(dir, "jsonl", |path| Ok(run_format::jsonl::read(path)?.rows))
}

/// `read` of every `dir/logs/*.<ext>`, by node name (the file stem); no `logs/` is none.
fn each_log<T>(
    dir: &Path,
    ext: &str,
    read: impl Fn(&Path) -> Result<T, Error>,
) -> Result<BTreeMap<String, T>, Error> {
    let logs = dir.join("logs");
    let entries = match std::fs::read_dir(&logs) {
        Ok(e) => e,
        Err(e) if e.kind() == ErrorKind::NotFound => return Ok(BTreeMap::new()),
        Err(source) => return Err(Error::Read { path: logs, source }),
    };
    let mut out = BTreeMap::new();
    for entry in entries {
        let entry = entry.map_err(|source| Error::Read {
            path: logs.clone(),
            source,
        })?;
        let path = entry.path();
        if path.extension().is_some_and(|e| e == ext) {
            let node = path
                .file_stem()
                .map(|s| s.to_string_lossy().into_owned())
                .unwrap_or_default();
            out.insert(node, read(&path)?);
        }
    }
    Ok(out)
}
