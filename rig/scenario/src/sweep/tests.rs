//! The sweep runner with a fake run (no boards): slices, rows, resume, merge.
use std::path::Path;
use std::sync::atomic::{AtomicBool, Ordering};

use run_format::Clock;

use super::*;

const RESUME: SweepOptions = SweepOptions {
    resume: true,
    keep_all: false,
};

fn base() -> Scenario {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../specs/power-estop-native.toml");
    Scenario::load(&path).unwrap()
}

fn plan(seeds: u64, shard: &str) -> Plan {
    Plan {
        scenario: "power-estop-native".into(),
        seeds,
        shard: shard.parse().unwrap(),
        variation: Variation::default(),
    }
}

/// A run that passes unless the e-stop came after 405 ms, taking 2 ms of "wall" time; it
/// writes a trace beside its report, as a run does.
fn fake(s: &Scenario, out: &Path) -> Result<Report, RunError> {
    std::fs::create_dir_all(out).unwrap();
    std::fs::write(out.join("trace.jsonl"), "{}\n").unwrap();
    std::fs::write(out.join("report.json"), "{}\n").unwrap();
    let mut r = Report::new(&s.name, Clock::Virtual);
    let at = s.power.as_ref().unwrap().estop[0].at_ms;
    r.passed = at <= 405;
    r.clock.run_ns = 1_200_000_000;
    r.clock.wall_ns = 2_000_000;
    Ok(r)
}

#[test]
fn a_slice_runs_its_seeds_writes_its_table_and_refuses_a_second_start() {
    let tmp = tempfile::tempdir().unwrap();
    let stop = AtomicBool::new(false);
    let mut seen = Vec::new();
    let o = run(
        &base(),
        &plan(10, "2/3"),
        tmp.path(),
        &SweepOptions::default(),
        &stop,
        fake,
        |r, k, n| seen.push((r.seed, k, n)),
    )
    .unwrap();
    assert_eq!(seen.iter().map(|s| s.0).collect::<Vec<_>>(), [1, 4, 7]);
    assert_eq!(seen.last().map(|s| (s.1, s.2)), Some((3, 3)));
    assert!(!o.interrupted);
    assert_eq!(o.summary.runs, 3);
    assert_eq!(o.summary.passed + o.summary.failed_seeds.len(), 3);
    let csv = std::fs::read_to_string(tmp.path().join("sweep.csv")).unwrap();
    assert_eq!(csv.lines().count(), 4, "{csv}");
    // A run that passed keeps its report only; a failed one everything.
    for r in &o.rows {
        let d = seed_dir(tmp.path(), r.seed);
        assert!(d.join("report.json").exists());
        assert_eq!(d.join("trace.jsonl").exists(), !r.passed, "seed {}", r.seed);
    }
    assert!(csv.starts_with("seed,passed,score,worst_latency_us"));
    let e = run(
        &base(),
        &plan(10, "2/3"),
        tmp.path(),
        &SweepOptions::default(),
        &stop,
        fake,
        |_, _, _| {},
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("add --resume"), "{e}");
    let e = run(
        &base(),
        &plan(12, "2/3"),
        tmp.path(),
        &RESUME,
        &stop,
        fake,
        |_, _, _| {},
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("--resume: this directory is the sweep"), "{e}");
}

#[test]
fn an_interrupted_sweep_keeps_its_runs_and_resumes() {
    let tmp = tempfile::tempdir().unwrap();
    let stop = AtomicBool::new(false);
    let mut count = 0;
    let o = run(
        &base(),
        &plan(6, "1/1"),
        tmp.path(),
        &SweepOptions::default(),
        &stop,
        |s, out| {
            count += 1;
            if count == 3 {
                // Ctrl-C during the third run: it ends interrupted.
                stop.store(true, Ordering::SeqCst);
                let mut r = fake(s, out)?;
                r.interrupted = true;
                return Ok(r);
            }
            fake(s, out)
        },
        |_, _, _| {},
    )
    .unwrap();
    assert!(o.interrupted);
    assert_eq!(o.rows.len(), 2);
    assert_eq!(o.summary.missing_seeds, [2, 3, 4, 5]);
    let stop = AtomicBool::new(false);
    let mut ran = Vec::new();
    let o = run(
        &base(),
        &plan(6, "1/1"),
        tmp.path(),
        &RESUME,
        &stop,
        |s, out| {
            ran.push(out.to_path_buf());
            fake(s, out)
        },
        |_, _, _| {},
    )
    .unwrap();
    assert_eq!(ran.len(), 4, "only the seeds not finished: {ran:?}");
    assert!(ran[0].ends_with("seed-000002"));
    assert_eq!(
        o.rows.iter().map(|r| r.seed).collect::<Vec<_>>(),
        [0, 1, 2, 3, 4, 5]
    );
    assert!(o.summary.missing_seeds.is_empty());
}

#[test]
fn slices_merge_into_one_table_and_bad_merges_are_refused() {
    let tmp = tempfile::tempdir().unwrap();
    let stop = AtomicBool::new(false);
    let dirs: Vec<_> = (1..=3).map(|k| tmp.path().join(format!("s{k}"))).collect();
    for (k, d) in dirs.iter().enumerate() {
        run(
            &base(),
            &plan(9, &format!("{}/3", k + 1)),
            d,
            &SweepOptions::default(),
            &stop,
            fake,
            |_, _, _| {},
        )
        .unwrap();
    }
    let all = merge(&dirs, &tmp.path().join("all")).unwrap();
    assert_eq!(all.runs, 9);
    assert!(all.missing_seeds.is_empty());
    assert_eq!(all.shards.len(), 3);
    let csv = std::fs::read_to_string(tmp.path().join("all/sweep.csv")).unwrap();
    let seeds: Vec<&str> = csv
        .lines()
        .skip(1)
        .map(|l| l.split(',').next().unwrap())
        .collect();
    assert_eq!(seeds, ["0", "1", "2", "3", "4", "5", "6", "7", "8"]);
    // Two slices only: the third's seeds are missing.
    let part = merge(&dirs[..2], &tmp.path().join("part")).unwrap();
    assert_eq!(part.missing_seeds, [2, 5, 8]);
    // The same slice twice, or a slice of another sweep.
    let e = merge(&[dirs[0].clone(), dirs[0].clone()], &tmp.path().join("x")).unwrap_err();
    assert!(e.to_string().contains("slice 1/3 is given twice"), "{e}");
    let other = tmp.path().join("other");
    run(
        &base(),
        &plan(10, "2/3"),
        &other,
        &SweepOptions::default(),
        &stop,
        fake,
        |_, _, _| {},
    )
    .unwrap();
    let e = merge(&[dirs[0].clone(), other], &tmp.path().join("y")).unwrap_err();
    assert!(e.to_string().contains("a slice of another sweep"), "{e}");
    let e = merge(&[tmp.path().to_path_buf()], &tmp.path().join("z")).unwrap_err();
    assert!(e.to_string().contains("not a sweep directory"), "{e}");
}

#[test]
fn a_row_cut_short_by_a_kill_is_dropped_and_run_again() {
    let tmp = tempfile::tempdir().unwrap();
    std::fs::write(
        tmp.path().join("rows.jsonl"),
        "{\"seed\":0,\"passed\":true,\"score\":null,\"worst_latency_us\":null,\"failed\":[],\"virtual_ms\":1.0,\"host_ms\":1.0}\n{\"seed\":1,\"pas",
    )
    .unwrap();
    let rows = read_rows(tmp.path()).unwrap();
    assert_eq!(rows.len(), 1);
}
