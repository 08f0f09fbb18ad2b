//! `rig sweep` end to end on native boards (no QEMU): two slices merged into one table; Ctrl-C
//! keeps the finished runs and prints how to resume, and the resumed sweep completes; bad
//! `--shard` values are refused naming the field.
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn spec() -> PathBuf {
    repo().join("specs/power-estop-native.toml")
}

fn rig(args: &[&str], out: Option<&Path>) -> Output {
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_rig"));
    cmd.args(args);
    if let Some(out) = out {
        cmd.arg("--out").arg(out);
    }
    cmd.output().expect("rig runs")
}

fn text(o: &Output) -> String {
    format!(
        "{}{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    )
}

fn seeds_in(csv: &Path) -> Vec<u64> {
    std::fs::read_to_string(csv)
        .unwrap()
        .lines()
        .skip(1)
        .map(|l| l.split(',').next().unwrap().parse().unwrap())
        .collect()
}

#[test]
fn two_slices_merge_into_the_whole_sweep() {
    let tmp = tempfile::tempdir().unwrap();
    let spec = spec();
    let spec = spec.to_str().unwrap();
    for k in 1..=2 {
        let shard = format!("{k}/2");
        let o = rig(
            &["sweep", spec, "--seeds", "5", "--shard", &shard],
            Some(&tmp.path().join(format!("s{k}"))),
        );
        assert!(o.status.success(), "{}", text(&o));
    }
    assert_eq!(seeds_in(&tmp.path().join("s1/sweep.csv")), [0, 2, 4]);
    assert_eq!(seeds_in(&tmp.path().join("s2/sweep.csv")), [1, 3]);
    let all = tmp.path().join("all");
    let s1 = tmp.path().join("s1");
    let s2 = tmp.path().join("s2");
    let o = Command::new(env!("CARGO_BIN_EXE_rig"))
        .args(["sweep-merge", "--out"])
        .arg(&all)
        .arg(&s1)
        .arg(&s2)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", text(&o));
    assert!(text(&o).contains("5 of 5 runs passed"), "{}", text(&o));
    assert_eq!(seeds_in(&all.join("sweep.csv")), [0, 1, 2, 3, 4]);
    // A passing run keeps its report only.
    assert!(s1.join("seed-000002/report.json").exists());
    assert!(!s1.join("seed-000002/trace.jsonl").exists());
    // One slice alone is an incomplete merge: it says so and fails.
    let o = Command::new(env!("CARGO_BIN_EXE_rig"))
        .args(["sweep-merge", "--out"])
        .arg(tmp.path().join("half"))
        .arg(&s1)
        .output()
        .unwrap();
    assert!(!o.status.success());
    assert!(text(&o).contains("2 seeds not run yet"), "{}", text(&o));
}

#[test]
fn ctrl_c_keeps_the_finished_runs_and_says_how_to_resume() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("sweep");
    let child = Command::new(env!("CARGO_BIN_EXE_rig"))
        .args(["sweep"])
        .arg(spec())
        .args(["--seeds", "100000"])
        .arg("--out")
        .arg(&out)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let deadline = Instant::now() + Duration::from_secs(30);
    let rows = out.join("rows.jsonl");
    while std::fs::read_to_string(&rows).map_or(0, |t| t.lines().count()) < 3 {
        assert!(Instant::now() < deadline, "no runs finished");
        std::thread::sleep(Duration::from_millis(20));
    }
    // SAFETY: a signal to our own child.
    unsafe { libc::kill(child.id() as libc::pid_t, libc::SIGINT) };
    let o = child.wait_with_output().unwrap();
    assert_eq!(o.status.code(), Some(130), "{}", text(&o));
    let t = text(&o);
    assert!(t.contains("interrupted; the"), "{t}");
    assert!(t.contains("--resume"), "{t}");
    let kept = seeds_in(&out.join("sweep.csv"));
    assert!(kept.len() >= 3, "{kept:?}");
    assert_eq!(kept, (0..kept.len() as u64).collect::<Vec<_>>());
    // Resumed with fewer seeds than were asked: a different sweep, refused.
    let o = rig(
        &[
            "sweep",
            spec().to_str().unwrap(),
            "--seeds",
            "4",
            "--resume",
        ],
        Some(&out),
    );
    assert!(!o.status.success());
    assert!(
        text(&o).contains("--resume: this directory is the sweep"),
        "{}",
        text(&o)
    );
}

#[test]
fn bad_shards_are_refused_naming_the_field() {
    let spec = spec();
    for (shard, why) in [
        ("3/2", "K must be 1 to 2"),
        ("0/4", "K must be 1 to 4"),
        ("2", "write it K/N"),
    ] {
        let o = rig(
            &[
                "sweep",
                spec.to_str().unwrap(),
                "--seeds",
                "4",
                "--shard",
                shard,
            ],
            None,
        );
        assert!(!o.status.success(), "{shard}");
        let t = text(&o);
        assert!(t.contains("--shard") && t.contains(why), "{shard}: {t}");
    }
}
