//! A run directory's files, as the scenario runner writes them (see `rig/scenario/README.md`).
//!
//! Readers are tolerant: unknown fields are ignored and fields added later (`wire`, `lines`,
//! `p99_us`) have defaults, so a report can be rebuilt from an older or newer run directory.
use std::collections::BTreeMap;
use std::io::ErrorKind;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::Error;

/// The wire of everything recorded without a `wire` field: the RS485 bus.
pub const BUS_WIRE: &str = "bus";

/// Baud rate of a wire that `report.json` does not list in `lines`.
pub const DEFAULT_BAUD: u32 = 1_000_000;

fn bus_wire() -> String {
    BUS_WIRE.to_string()
}

fn default_baud() -> u32 {
    DEFAULT_BAUD
}

/// One wire character of `trace.jsonl`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct WireByte {
    /// Node that drove it.
    pub node: String,
    /// Byte driven.
    pub byte: u8,
    /// Byte receivers saw (differs from `byte` when collided).
    pub line: u8,
    /// Wire start (start bit's leading edge), µs of run time (virtual clock).
    pub start_us: f64,
    /// Wire end (stop bit's end), µs of run time.
    pub end_us: f64,
    /// Collided with another driver's character.
    #[serde(default)]
    pub collided: bool,
    /// Which line: `bus`, `ax12:<board>` or `link:<board>`.
    #[serde(default = "bus_wire")]
    pub wire: String,
}

/// One decoded frame (or decode error) of `frames.jsonl`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Frame {
    /// Node that drove it.
    pub node: String,
    /// Wire start of its first byte, µs.
    pub start_us: f64,
    /// Wire end of its last byte, µs.
    pub end_us: f64,
    /// Source address (decoded frames).
    #[serde(default)]
    pub src: Option<u8>,
    /// Destination address (decoded frames).
    #[serde(default)]
    pub dst: Option<u8>,
    /// The message as the protocol crate displays it, or the decode error.
    #[serde(default)]
    pub text: String,
    /// A decode error (garbage, bad CRC, ...).
    #[serde(default)]
    pub error: bool,
    /// Which line.
    #[serde(default = "bus_wire")]
    pub wire: String,
    /// For an answer: its latency on the wire as the runner measured it, µs.
    #[serde(default)]
    pub latency_us: Option<f64>,
}

/// One checked expectation of `report.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Assertion {
    /// What was checked.
    pub name: String,
    /// Whether it held.
    pub passed: bool,
    /// What was measured (`null`: nothing, e.g. a servo that never arrived).
    #[serde(default)]
    pub measured: serde_json::Value,
    /// The limit it was held against (a number, or `[low, high]`).
    #[serde(default)]
    pub limit: serde_json::Value,
    /// The unit of `measured` and `limit` (`ms`, `µs`; empty for counts).
    #[serde(default)]
    pub unit: String,
}

/// Answer latency figures of one node.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Latency {
    /// The clock of the figures (`guest`: the firmware's own).
    #[serde(default = "guest_clock")]
    pub clock: String,
    /// Question/answer pairs.
    #[serde(default)]
    pub count: usize,
    /// Smallest, µs.
    pub min_us: f64,
    /// Median, µs.
    pub median_us: f64,
    /// Largest, µs.
    pub max_us: f64,
    /// 99th percentile, µs, when the runner gives it.
    #[serde(default)]
    pub p99_us: Option<f64>,
}

fn guest_clock() -> String {
    "guest".to_string()
}

/// Bus health of `report.json` (every figure optional).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct BusHealth {
    /// Frames decoded.
    pub frames: usize,
    /// Decode errors.
    pub decode_errors: usize,
    /// Collisions counted by the hub.
    pub collisions: u64,
    /// Polls without an answer in time.
    pub timeouts: usize,
    /// Polls sent.
    pub polls: usize,
    /// Boards that never answered the bus master.
    pub absent: Vec<u8>,
    /// How long discovery took, ms of run time: the scenario's time zero.
    pub discovery_ms: Option<f64>,
}

/// One servo of a move order and when it arrived.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Arrival {
    /// Global servo ID.
    pub id: u8,
    /// Destination.
    pub destination: u16,
    /// ms after the order went on the wire, if it arrived.
    #[serde(default)]
    pub after_ms: Option<f64>,
}

/// One wire of the run and its baud rate.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Line {
    /// `bus`, `ax12:<board>` or `link:<board>`.
    pub name: String,
    /// Baud rate (8N1).
    #[serde(default = "default_baud")]
    pub baud: u32,
}

/// `report.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Report {
    /// Scenario name.
    pub scenario: String,
    /// Every assertion held and the run was not interrupted.
    pub passed: bool,
    /// The run was stopped early (Ctrl-C).
    #[serde(default)]
    pub interrupted: bool,
    /// Each checked expectation.
    #[serde(default)]
    pub assertions: Vec<Assertion>,
    /// Answer latency per node.
    #[serde(default)]
    pub latency: BTreeMap<String, Latency>,
    /// Bus health.
    #[serde(default)]
    pub bus: BusHealth,
    /// Arrivals per move order, as the runner wrote them (see [`Report::arrivals`]).
    #[serde(default, rename = "arrivals")]
    pub arrivals_raw: serde_json::Value,
    /// The wires and their baud rates.
    #[serde(default)]
    pub lines: Vec<Line>,
    /// Answer latency per node as the boards measured it themselves (guest clock).
    #[serde(default)]
    pub firmware_latency: BTreeMap<String, Latency>,
    /// The clock's figures, when the runner gives them.
    #[serde(default)]
    pub clock: Option<ClockFigures>,
    /// Boards that left the run early: node → `{kind, at_ms, ...}`.
    #[serde(default)]
    pub faults: BTreeMap<String, serde_json::Value>,
    /// What in the spec cannot hold as written (`file:line:column: ...`), found before the run.
    #[serde(default)]
    pub warnings: Vec<String>,
}

/// The clock figures of `report.json` that people read (every one optional).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct ClockFigures {
    /// The clock of the run (`virtual`).
    pub clock: String,
    /// Its resolution, ns.
    pub resolution_ns: Option<u64>,
    /// The lockstep quantum, ns.
    pub quantum_ns: Option<u64>,
    /// Worst error of a byte's delivery time, ns.
    pub delivery_error_max_ns: Option<u64>,
    /// Virtual time run, s.
    pub virtual_s: Option<f64>,
    /// Host time it took, s.
    pub wall_s: Option<f64>,
    /// Virtual time over host time.
    pub real_time_factor: Option<f64>,
    /// On the host clock: each board's own clock against the host's.
    pub board_clocks: BTreeMap<String, BoardClock>,
}

/// A board's own clock against the host's over a run.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct BoardClock {
    /// The board's time between its first and last timestamped lines, s.
    pub board_s: f64,
    /// The host's time between reading them, s.
    pub host_s: f64,
    /// (board − host) / host, percent.
    pub drift_pct: f64,
}

/// The arrivals of one checked move order.
#[derive(Debug, Clone, PartialEq)]
pub struct OrderArrivals {
    /// The spec's stimulus index, when the runner names it.
    pub stimulus: Option<usize>,
    /// Each servo of the order.
    pub servos: Vec<Arrival>,
}

impl Report {
    /// The arrivals per checked order. Reads both shapes the runner may write: an array per
    /// order of `{stimulus, id, destination, after_ms}` (`stimulus` optional), or an array of `{stimulus, servos: [...]}`
    /// (also `arrivals: [...]`). Entries of another shape are skipped.
    pub fn arrivals(&self) -> Vec<OrderArrivals> {
        let Some(orders) = self.arrivals_raw.as_array() else {
            return Vec::new();
        };
        let servos = |v: &serde_json::Value| -> Vec<Arrival> {
            v.as_array()
                .map(|a| {
                    a.iter()
                        .filter_map(|e| serde_json::from_value(e.clone()).ok())
                        .collect()
                })
                .unwrap_or_default()
        };
        orders
            .iter()
            .map(|order| match order {
                serde_json::Value::Object(o) => OrderArrivals {
                    stimulus: o
                        .get("stimulus")
                        .and_then(serde_json::Value::as_u64)
                        .map(|s| s as usize),
                    servos: servos(o.get("servos").or(o.get("arrivals")).unwrap_or(order)),
                },
                // The runner's shape: each servo's entry names its stimulus.
                _ => OrderArrivals {
                    stimulus: order
                        .get(0)
                        .and_then(|e| e.get("stimulus"))
                        .and_then(serde_json::Value::as_u64)
                        .map(|s| s as usize),
                    servos: servos(order),
                },
            })
            .collect()
    }

    /// The baud rate of `wire` (`lines`, else [`DEFAULT_BAUD`]).
    pub fn baud(&self, wire: &str) -> u32 {
        baud_of(&self.lines, wire)
    }
}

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
    /// `servos.csv`, if present.
    pub servos: Option<Vec<ServoSample>>,
    /// `logs/<node>.log` per node (lines), sorted by node.
    pub logs: BTreeMap<String, Vec<String>>,
}

impl RunDir {
    /// Reads `dir`: `report.json` must be there; `trace.jsonl`, `frames.jsonl`, `servos.csv`
    /// and `logs/` may be missing (an interrupted run), but must be well-formed when present.
    pub fn load(dir: &Path) -> Result<RunDir, Error> {
        Ok(RunDir {
            dir: dir.to_path_buf(),
            report: read_report(dir)?,
            trace: optional(read_trace(dir))?,
            frames: optional(read_frames(dir))?,
            servos: optional(read_servos(dir))?,
            logs: read_logs(dir)?,
        })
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

/// Reads `dir/report.json`.
pub fn read_report(dir: &Path) -> Result<Report, Error> {
    let path = dir.join("report.json");
    let text = read(&path)?;
    serde_json::from_str(&text).map_err(|e| {
        let line = e.line().max(1);
        Error::json(path, line, e)
    })
}

/// Reads a JSON-lines file: one `T` per non-blank line.
pub fn read_jsonl<T: serde::de::DeserializeOwned>(path: &Path) -> Result<Vec<T>, Error> {
    let text = read(path)?;
    text.lines()
        .enumerate()
        .filter(|(_, l)| !l.trim().is_empty())
        .map(|(i, l)| {
            serde_json::from_str(l).map_err(|e| Error::json(path.to_path_buf(), i + 1, e))
        })
        .collect()
}

/// Reads `dir/trace.jsonl`.
pub fn read_trace(dir: &Path) -> Result<Vec<WireByte>, Error> {
    read_jsonl(&dir.join("trace.jsonl"))
}

/// Reads `dir/frames.jsonl`.
pub fn read_frames(dir: &Path) -> Result<Vec<Frame>, Error> {
    read_jsonl(&dir.join("frames.jsonl"))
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
        if path.extension().is_some_and(|e| e == "log") {
            let node = path
                .file_stem()
                .map(|s| s.to_string_lossy().into_owned())
                .unwrap_or_default();
            let bytes = std::fs::read(&path).map_err(|source| Error::Read {
                path: path.clone(),
                source,
            })?;
            let text = String::from_utf8_lossy(&bytes);
            out.insert(node, text.lines().map(str::to_string).collect());
        }
    }
    Ok(out)
}

/// Answer latencies (µs, the firmware's guest clock) from a board's log lines
/// `... latency q_end=<µs> a_start=<µs>`.
pub fn guest_latencies(log: &[String]) -> Vec<f64> {
    log.iter()
        .filter_map(|l| {
            let rest = &l[l.find("latency ")? + "latency ".len()..];
            let mut q_end = None;
            let mut a_start = None;
            for field in rest.split_whitespace() {
                if let Some(v) = field.strip_prefix("q_end=") {
                    q_end = v.parse::<u64>().ok();
                } else if let Some(v) = field.strip_prefix("a_start=") {
                    a_start = v.parse::<u64>().ok();
                }
            }
            Some(a_start?.checked_sub(q_end?)? as f64)
        })
        .collect()
}

/// A question and the answer to it on the wire.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Exchange {
    /// The wire.
    pub wire: String,
    /// Node that answered.
    pub node: String,
    /// Question end, µs (virtual clock).
    pub q_end_us: f64,
    /// Answer start, µs (virtual clock).
    pub a_start_us: f64,
}

/// Question/answer pairs on the wire: every answer the runner paired with its question
/// (`latency_us` in `frames.jsonl`; the pairing rule lives in the runner alone, so the page
/// shows the same exchanges as `report.json`).
pub fn exchanges(frames: &[Frame]) -> Vec<Exchange> {
    frames
        .iter()
        .filter_map(|a| {
            let latency = a.latency_us?;
            Some(Exchange {
                wire: a.wire.clone(),
                node: a.node.clone(),
                q_end_us: a.start_us - latency,
                a_start_us: a.start_us,
            })
        })
        .collect()
}
