//! What a sweep writes: one row per finished run (`rows.jsonl`, appended as each run ends, so
//! an interrupted sweep keeps every finished run), the table people read (`sweep.csv`) and the
//! summary (`summary.json`, also printed).
use std::io::Write;
use std::path::Path;

use serde::{Deserialize, Serialize};

use super::{Plan, SweepError};
use crate::Report;

/// One run of the sweep.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SweepRow {
    /// Its seed.
    pub seed: u64,
    /// Every expectation held.
    pub passed: bool,
    /// The referee's score (match scenarios: `report.json`'s `match.score`).
    pub score: Option<i64>,
    /// The worst answer latency on the wire of any board (µs), if any board answered.
    pub worst_latency_us: Option<f64>,
    /// The expectations that failed.
    pub failed: Vec<String>,
    /// Virtual time run (ms).
    pub virtual_ms: f64,
    /// Wall time the run took (ms).
    pub host_ms: f64,
}

impl SweepRow {
    /// The row of seed `seed`'s report.
    pub fn of(seed: u64, report: &Report) -> SweepRow {
        SweepRow {
            seed,
            passed: report.passed,
            score: report.r#match.as_ref().map(|m| i64::from(m.score)),
            worst_latency_us: report
                .latency
                .values()
                .map(|l| l.max_ns)
                .max()
                .map(|ns| ns as f64 / 1e3),
            failed: report
                .assertions
                .iter()
                .filter(|a| !a.passed)
                .map(|a| a.name.clone())
                .collect(),
            virtual_ms: report.clock.run_ns as f64 / 1e6,
            host_ms: report.clock.wall_ns as f64 / 1e6,
        }
    }
}

/// A sweep's (or a merge's) summary.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SweepSummary {
    /// The scenario.
    pub scenario: String,
    /// Seeds of the whole sweep (`0..seeds`).
    pub seeds: u64,
    /// The slices these rows come from.
    pub shards: Vec<super::Shard>,
    /// Runs finished.
    pub runs: usize,
    /// Runs that passed.
    pub passed: usize,
    /// Seeds that failed, in order.
    pub failed_seeds: Vec<u64>,
    /// Seeds of these slices with no finished run (interrupted, or a slice not merged in).
    pub missing_seeds: Vec<u64>,
    /// The worst latency of all runs (µs).
    pub worst_latency_us: Option<f64>,
    /// The referee's scores of the match runs: lowest, median, highest.
    #[serde(default)]
    pub score: Option<[i64; 3]>,
    /// Virtual time of all runs (s).
    pub virtual_s: f64,
    /// Wall time of all runs (s).
    pub host_s: f64,
}

impl SweepSummary {
    /// The summary of `rows` of the sweep `plan`, over the slices `shards`.
    pub fn of(plan: &Plan, shards: Vec<super::Shard>, rows: &[SweepRow]) -> SweepSummary {
        let done: std::collections::BTreeSet<u64> = rows.iter().map(|r| r.seed).collect();
        SweepSummary {
            scenario: plan.scenario.clone(),
            seeds: plan.seeds,
            missing_seeds: (0..plan.seeds)
                .filter(|s| shards.iter().any(|sh| sh.has(*s)) && !done.contains(s))
                .collect(),
            shards,
            runs: rows.len(),
            passed: rows.iter().filter(|r| r.passed).count(),
            failed_seeds: rows.iter().filter(|r| !r.passed).map(|r| r.seed).collect(),
            worst_latency_us: rows
                .iter()
                .filter_map(|r| r.worst_latency_us)
                .fold(None, |w, l| Some(w.map_or(l, |w: f64| w.max(l)))),
            score: {
                let mut scores: Vec<i64> = rows.iter().filter_map(|r| r.score).collect();
                scores.sort_unstable();
                match (scores.first(), scores.last()) {
                    (Some(&lo), Some(&hi)) => Some([lo, scores[scores.len() / 2], hi]),
                    _ => None,
                }
            },
            virtual_s: rows.iter().map(|r| r.virtual_ms).sum::<f64>() / 1e3,
            host_s: rows.iter().map(|r| r.host_ms).sum::<f64>() / 1e3,
        }
    }

    /// What people read.
    pub fn text(&self) -> String {
        let shards: Vec<String> = self.shards.iter().map(|s| s.to_string()).collect();
        let mut t = format!(
            "{}: {} of {} runs passed (seeds 0..{}, slices {}); {:.1} s of virtual time in {:.1} s of host time ({:.0}x real time)",
            self.scenario,
            self.passed,
            self.runs,
            self.seeds,
            shards.join(", "),
            self.virtual_s,
            self.host_s,
            if self.host_s > 0.0 { self.virtual_s / self.host_s } else { 0.0 },
        );
        if let Some(w) = self.worst_latency_us {
            t.push_str(&format!("; worst answer latency {w:.1} µs"));
        }
        if let Some([lo, median, hi]) = self.score {
            t.push_str(&format!(
                "; score (referee) {lo} / {median} / {hi} (lowest / median / highest)"
            ));
        }
        if !self.failed_seeds.is_empty() {
            t.push_str(&format!("\nfailed seeds: {:?}", self.failed_seeds));
        }
        if !self.missing_seeds.is_empty() {
            t.push_str(&format!(
                "\n{} seeds not run yet (first: {:?})",
                self.missing_seeds.len(),
                &self.missing_seeds[..self.missing_seeds.len().min(10)]
            ));
        }
        t
    }
}

/// Appends `row` to `dir/rows.jsonl`.
pub fn append_row(dir: &Path, row: &SweepRow) -> Result<(), SweepError> {
    let path = dir.join("rows.jsonl");
    let mut f = std::fs::OpenOptions::new()
        .create(true)
        .append(true)
        .open(&path)
        .map_err(|source| SweepError::Io {
            path: path.clone(),
            source,
        })?;
    let line = serde_json::to_string(row).expect("a row serialises");
    writeln!(f, "{line}").map_err(|source| SweepError::Io { path, source })
}

/// The rows of `dir/rows.jsonl` (none if there is no file). A last line cut short (a sweep
/// killed while writing it) is dropped: that run is run again.
pub fn read_rows(dir: &Path) -> Result<Vec<SweepRow>, SweepError> {
    let path = dir.join("rows.jsonl");
    let text = match std::fs::read_to_string(&path) {
        Ok(t) => t,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(Vec::new()),
        Err(source) => return Err(SweepError::Io { path, source }),
    };
    let lines: Vec<&str> = text.lines().filter(|l| !l.trim().is_empty()).collect();
    let mut rows = Vec::new();
    for (i, l) in lines.iter().enumerate() {
        match serde_json::from_str(l) {
            Ok(r) => rows.push(r),
            Err(_) if i + 1 == lines.len() && !text.ends_with('\n') => break,
            Err(source) => {
                return Err(SweepError::Json {
                    path,
                    line: i + 1,
                    source,
                })
            }
        }
    }
    Ok(rows)
}

/// Writes `sweep.csv` (rows by seed) and `summary.json` into `dir`.
pub fn write_table(
    dir: &Path,
    rows: &[SweepRow],
    summary: &SweepSummary,
) -> Result<(), SweepError> {
    let mut rows = rows.to_vec();
    rows.sort_by_key(|r| r.seed);
    let mut csv = String::from("seed,passed,score,worst_latency_us,virtual_ms,host_ms,failed\n");
    for r in &rows {
        csv.push_str(&format!(
            "{},{},{},{},{:.3},{:.3},\"{}\"\n",
            r.seed,
            r.passed,
            r.score.map_or(String::new(), |s| s.to_string()),
            r.worst_latency_us
                .map_or(String::new(), |l| format!("{l:.3}")),
            r.virtual_ms,
            r.host_ms,
            r.failed.join("; ").replace('"', "'"),
        ));
    }
    let write = |name: &str, text: String| {
        let path = dir.join(name);
        std::fs::write(&path, text).map_err(|source| SweepError::Io { path, source })
    };
    write("sweep.csv", csv)?;
    write(
        "summary.json",
        serde_json::to_string_pretty(summary).expect("a summary serialises") + "\n",
    )
}
