//! `rig sweep SPEC --seeds N [--shard K/N]`: one scenario over seeded variations, one table;
//! `rig sweep-merge --out DIR SLICE...`: the slices of a CI matrix joined (see
//! `rig_scenario::sweep`).
use std::path::PathBuf;
use std::process::ExitCode;

use rig_scenario::sweep::{self, Plan, Shard, SweepOptions, Variation};
use rig_scenario::{RunOptions, Scenario};

use crate::firmware_dir::firmware_dir;
use crate::stop::StopFlag;

/// Arguments of `rig sweep`.
#[derive(clap::Args)]
pub struct SweepArgs {
    /// The scenario file (e.g. specs/power-estop-native.toml).
    pub spec: PathBuf,
    /// How many seeds: seeds 0..N (seed 0 is the spec as written).
    #[arg(long, value_parser = clap::value_parser!(u64).range(1..=1_000_000))]
    pub seeds: u64,
    /// Run only slice K of N of the seeds (those with seed % N == K - 1), for a CI matrix;
    /// join the slices with `rig sweep-merge`.
    #[arg(long, value_name = "K/N", default_value = "1/1")]
    pub shard: Shard,
    /// The sweep directory (default: runs/sweep-<scenario>[-K-of-N]).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Go on with the sweep already in --out: its finished runs are kept.
    #[arg(long)]
    pub resume: bool,
    /// Keep every run's whole directory (by default a run that passed keeps its report.json
    /// only, a failed one everything).
    #[arg(long)]
    pub keep_all: bool,
    /// Each seed moves the chassis's start by up to this in x and in y (mm).
    #[arg(long, default_value_t = Variation::default().start_mm)]
    pub start_jitter_mm: f64,
    /// ... and its heading by up to this (mrad).
    #[arg(long, default_value_t = Variation::default().heading_mrad)]
    pub heading_jitter_mrad: f64,
    /// ... and each e-stop change of [power] by up to this (ms).
    #[arg(long, default_value_t = Variation::default().estop_ms)]
    pub estop_jitter_ms: u64,
}

/// Arguments of `rig sweep-merge`.
#[derive(clap::Args)]
pub struct MergeArgs {
    /// Where the joined sweep.csv and summary.json go.
    #[arg(long)]
    pub out: PathBuf,
    /// The slices' sweep directories.
    #[arg(required = true)]
    pub slices: Vec<PathBuf>,
}

pub fn run(args: SweepArgs) -> Result<ExitCode, String> {
    let base = Scenario::load(&args.spec).map_err(|e| e.to_string())?;
    for w in &base.warnings {
        eprintln!("rig sweep: warning: {w}");
    }
    let stop = StopFlag::install()?;
    let plan = Plan {
        scenario: base.name.clone(),
        seeds: args.seeds,
        shard: args.shard,
        variation: Variation {
            start_mm: args.start_jitter_mm,
            heading_mrad: args.heading_jitter_mrad,
            estop_ms: args.estop_jitter_ms,
        },
    };
    let dir = args.out.clone().unwrap_or_else(|| {
        let slice = if args.shard == Shard::ALL {
            String::new()
        } else {
            format!("-{}-of-{}", args.shard.k, args.shard.n)
        };
        PathBuf::from("runs").join(format!("sweep-{}{slice}", base.name))
    });
    let opts = SweepOptions {
        resume: args.resume,
        keep_all: args.keep_all,
    };
    let flag = stop.flag();
    let opts_keep_all = args.keep_all;
    let outcome = sweep::run(
        &base,
        &plan,
        &dir,
        &opts,
        &flag,
        |scenario, out| {
            let opts = RunOptions {
                interrupt: Some(stop.flag()),
                // A passing run keeps its report only (prune): never write the rest.
                only_report_when_passed: !opts_keep_all,
                ..RunOptions::new(out, firmware_dir())
            };
            rig_scenario::run(scenario, &opts)
        },
        |row, k, n| {
            let latency = row
                .worst_latency_us
                .map_or(String::new(), |l| format!(", worst latency {l:.1} µs"));
            let verdict = if row.passed {
                "passed".to_string()
            } else {
                format!("FAILED ({})", row.failed.join("; "))
            };
            println!(
                "seed {} ({k}/{n}): {verdict}{latency}, {:.0} ms in {:.0} ms",
                row.seed, row.virtual_ms, row.host_ms
            );
        },
    )
    .map_err(|e| e.to_string())?;
    println!("{}", outcome.summary.text());
    println!(
        "sweep directory: {} (sweep.csv, summary.json, seed-*/)",
        dir.display()
    );
    if outcome.interrupted {
        let mut again = format!(
            "rig sweep {} --seeds {} --shard {} --out {} --resume",
            args.spec.display(),
            args.seeds,
            args.shard,
            dir.display()
        );
        if args.keep_all {
            again.push_str(" --keep-all");
        }
        eprintln!(
            "rig sweep: interrupted; the {} finished runs are kept. Resume with:\n  {again}",
            outcome.rows.len()
        );
        return Ok(ExitCode::from(130));
    }
    Ok(if outcome.summary.failed_seeds.is_empty() {
        ExitCode::SUCCESS
    } else {
        ExitCode::FAILURE
    })
}

pub fn merge(args: MergeArgs) -> Result<ExitCode, String> {
    let summary = sweep::merge(&args.slices, &args.out).map_err(|e| e.to_string())?;
    println!("{}", summary.text());
    println!(
        "merged into {} (sweep.csv, summary.json)",
        args.out.display()
    );
    Ok(
        if summary.failed_seeds.is_empty() && summary.missing_seeds.is_empty() {
            ExitCode::SUCCESS
        } else {
            ExitCode::FAILURE
        },
    )
}
