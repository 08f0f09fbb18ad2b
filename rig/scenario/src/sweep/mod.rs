//! `rig sweep`: one scenario over many seeded variations (`vary`), one run directory per
//! seed, one table (`table`); `--shard K/N` runs one slice of the seeds (`shard`) and
//! [`merge`] joins the slices' tables, so a CI matrix spreads a sweep over machines.
//!
//! A sweep directory holds `plan.json` (what the sweep is: scenario, seeds, variation, this
//! slice), `seed-NNNNNN/` (each run's directory, as `rig run` writes it), `rows.jsonl` (one
//! row per finished run, appended as it ends), `sweep.csv` and `summary.json`. Interrupted
//! (Ctrl-C), it keeps every finished run and `--resume` goes on from there; a run cut short is
//! not counted and runs again.
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};

use serde::{Deserialize, Serialize};

use crate::{Report, RunError, Scenario};

mod shard;
mod table;
mod vary;

pub use shard::{Shard, ShardError};
pub use table::{read_rows, SweepRow, SweepSummary};
pub use vary::Variation;

/// What a sweep is: the same plan on every machine of a matrix, but for its slice.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Plan {
    /// The scenario's name.
    pub scenario: String,
    /// Seeds `0..seeds`.
    pub seeds: u64,
    /// This machine's slice.
    pub shard: Shard,
    /// What each seed varies.
    pub variation: Variation,
}

/// Why a sweep or a merge cannot go on.
#[derive(Debug, thiserror::Error)]
pub enum SweepError {
    /// A file could not be read or written.
    #[error("{}: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// What went wrong.
        source: std::io::Error,
    },
    /// A file is not what a sweep writes.
    #[error("{}:{line}: not a sweep file: {source}", path.display())]
    Json {
        /// The file.
        path: PathBuf,
        /// Its line (1 for whole-file JSON).
        line: usize,
        /// What went wrong.
        source: serde_json::Error,
    },
    /// The directory holds a sweep already and `--resume` was not given.
    #[error("{} holds a sweep already ({}): add --resume to go on with it, or choose another --out", dir.display(), dir.join("plan.json").display())]
    Exists {
        /// The directory.
        dir: PathBuf,
    },
    /// `--resume` (or a merge) found a different sweep.
    #[error("{}: {what}", dir.display())]
    Mismatch {
        /// The directory.
        dir: PathBuf,
        /// What differs.
        what: String,
    },
    /// A run could not be carried out.
    #[error("seed {seed}: {source}")]
    Run {
        /// Its seed.
        seed: u64,
        /// Why.
        source: RunError,
    },
}

/// How a sweep runs, beyond what it is.
#[derive(Debug, Clone, Copy, Default)]
pub struct SweepOptions {
    /// Go on with the sweep already in the directory (its finished runs are kept).
    pub resume: bool,
    /// Keep every run's whole directory; by default a run that passed keeps only its
    /// `report.json` (a 1 s run writes about 3 MB: a thousand would fill a CI disk), and a
    /// failed run keeps everything.
    pub keep_all: bool,
}

/// How a sweep ended.
#[derive(Debug)]
pub struct Outcome {
    /// Every finished run of this slice (earlier ones too, with `--resume`).
    pub rows: Vec<SweepRow>,
    /// The summary, as written to `summary.json`.
    pub summary: SweepSummary,
    /// Ctrl-C stopped it before the last seed.
    pub interrupted: bool,
}

/// The run directory of `seed` in sweep directory `dir`.
pub fn seed_dir(dir: &Path, seed: u64) -> PathBuf {
    dir.join(format!("seed-{seed:06}"))
}

fn read_plan(dir: &Path) -> Result<Option<Plan>, SweepError> {
    let path = dir.join("plan.json");
    match std::fs::read_to_string(&path) {
        Ok(text) => serde_json::from_str(&text)
            .map(Some)
            .map_err(|source| SweepError::Json {
                path,
                line: 1,
                source,
            }),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(None),
        Err(source) => Err(SweepError::Io { path, source }),
    }
}

/// Runs the seeds of `plan.shard` of `base` into `dir`, each through `run_one` (the scenario as
/// its seed varies it, its run directory); `progress` hears of each finished row. Stops
/// between runs, and the run in progress stops, when `stop` is set.
pub fn run(
    base: &Scenario,
    plan: &Plan,
    dir: &Path,
    opts: &SweepOptions,
    stop: &AtomicBool,
    mut run_one: impl FnMut(&Scenario, &Path) -> Result<Report, RunError>,
    mut progress: impl FnMut(&SweepRow, usize, usize),
) -> Result<Outcome, SweepError> {
    let io = |path: &Path| {
        let path = path.to_path_buf();
        move |source| SweepError::Io { path, source }
    };
    std::fs::create_dir_all(dir).map_err(io(dir))?;
    match (read_plan(dir)?, opts.resume) {
        (Some(_), false) => {
            return Err(SweepError::Exists {
                dir: dir.to_path_buf(),
            })
        }
        (Some(old), true) if old != *plan => {
            return Err(SweepError::Mismatch {
                dir: dir.to_path_buf(),
                what: format!("--resume: this directory is the sweep {old:?}, not {plan:?}"),
            })
        }
        _ => {}
    }
    let plan_path = dir.join("plan.json");
    std::fs::write(
        &plan_path,
        serde_json::to_string_pretty(plan).expect("a plan serialises") + "\n",
    )
    .map_err(io(&plan_path))?;
    let mut rows = read_rows(dir)?;
    let seeds: Vec<u64> = (0..plan.seeds).filter(|s| plan.shard.has(*s)).collect();
    let todo: Vec<u64> = seeds
        .iter()
        .copied()
        .filter(|s| !rows.iter().any(|r| r.seed == *s))
        .collect();
    let total = seeds.len();
    let mut interrupted = false;
    for seed in todo {
        if stop.load(Ordering::SeqCst) {
            interrupted = true;
            break;
        }
        let scenario = plan.variation.apply(base, seed);
        let out = seed_dir(dir, seed);
        let report = run_one(&scenario, &out).map_err(|source| SweepError::Run { seed, source })?;
        if report.interrupted {
            interrupted = true;
            break;
        }
        let row = SweepRow::of(seed, &report);
        table::append_row(dir, &row)?;
        if row.passed && !opts.keep_all {
            prune(&out)?;
        }
        rows.push(row);
        progress(rows.last().expect("just pushed"), rows.len(), total);
    }
    rows.sort_by_key(|r| r.seed);
    let summary = SweepSummary::of(plan, vec![plan.shard], &rows);
    table::write_table(dir, &rows, &summary)?;
    Ok(Outcome {
        rows,
        summary,
        interrupted,
    })
}

/// Removes everything of a run directory but its `report.json`.
fn prune(out: &Path) -> Result<(), SweepError> {
    let io = |path: PathBuf| move |source| SweepError::Io { path, source };
    let entries = std::fs::read_dir(out).map_err(io(out.to_path_buf()))?;
    for entry in entries {
        let path = entry.map_err(io(out.to_path_buf()))?.path();
        if path.file_name().is_some_and(|n| n == "report.json") {
            continue;
        }
        let removed = if path.is_dir() {
            std::fs::remove_dir_all(&path)
        } else {
            std::fs::remove_file(&path)
        };
        removed.map_err(io(path))?;
    }
    Ok(())
}

/// Joins the sweep directories `dirs` (the slices of one sweep, from the machines of a matrix)
/// into `out`: their rows in one `sweep.csv` and one `summary.json`. Refused when they are not
/// slices of one sweep, or two hold the same seed.
pub fn merge(dirs: &[PathBuf], out: &Path) -> Result<SweepSummary, SweepError> {
    let mut plan: Option<Plan> = None;
    let mut shards = Vec::new();
    let mut rows: BTreeMap<u64, (SweepRow, PathBuf)> = BTreeMap::new();
    for dir in dirs {
        let p = read_plan(dir)?.ok_or_else(|| SweepError::Mismatch {
            dir: dir.clone(),
            what: "no plan.json: not a sweep directory (rig sweep --out writes one)".into(),
        })?;
        if let Some(first) = &plan {
            let same = first.scenario == p.scenario
                && first.seeds == p.seeds
                && first.variation == p.variation
                && first.shard.n == p.shard.n;
            if !same {
                return Err(SweepError::Mismatch {
                    dir: dir.clone(),
                    what: format!(
                        "a slice of another sweep ({} seeds 0..{}, shard {}) than the first ({} seeds 0..{}, shard {})",
                        p.scenario, p.seeds, p.shard, first.scenario, first.seeds, first.shard
                    ),
                });
            }
        }
        if shards.contains(&p.shard) {
            return Err(SweepError::Mismatch {
                dir: dir.clone(),
                what: format!("slice {} is given twice", p.shard),
            });
        }
        shards.push(p.shard);
        for row in read_rows(dir)? {
            if let Some((_, other)) = rows.get(&row.seed) {
                return Err(SweepError::Mismatch {
                    dir: dir.clone(),
                    what: format!("seed {} is also in {}", row.seed, other.display()),
                });
            }
            rows.insert(row.seed, (row, dir.clone()));
        }
        plan.get_or_insert(p);
    }
    let Some(plan) = plan else {
        return Err(SweepError::Mismatch {
            dir: out.to_path_buf(),
            what: "nothing to merge: give the sweep directories of the slices".into(),
        });
    };
    shards.sort_by_key(|s| s.k);
    let rows: Vec<SweepRow> = rows.into_values().map(|(r, _)| r).collect();
    std::fs::create_dir_all(out).map_err(|source| SweepError::Io {
        path: out.to_path_buf(),
        source,
    })?;
    let mut summary = SweepSummary::of(&plan, shards, &rows);
    // A slice left out of the merge is missing too.
    summary.missing_seeds = (0..plan.seeds)
        .filter(|s| !rows.iter().any(|r| r.seed == *s))
        .collect();
    table::write_table(out, &rows, &summary)?;
    Ok(summary)
}

#[cfg(test)]
mod tests;
