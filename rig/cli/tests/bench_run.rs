//! `rig run SPEC --bench BENCH.toml` refuses what cannot work before anything starts, naming
//! the file, the place and the fix.
use std::path::PathBuf;
use std::process::{Command, Output};

fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn run_bench(bench: &str, extra: &[&str]) -> (Output, String) {
    let tmp = tempfile::tempdir().unwrap();
    let file = tmp.path().join("bench.toml");
    std::fs::write(&file, bench).unwrap();
    let spec = repo().join("specs/servo-move-seed.toml");
    let out = Command::new(env!("CARGO_BIN_EXE_rig"))
        .arg("run")
        .arg(&spec)
        .arg("--bench")
        .arg(&file)
        .arg("--out")
        .arg(tmp.path().join("out"))
        .args(extra)
        .output()
        .unwrap();
    let text = format!(
        "{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    (out, text)
}

#[test]
fn a_board_the_spec_does_not_have_is_refused_where_it_is_written() {
    let (out, text) = run_bench(
        "[board.mf1]\nqemu = true\n[board.mf3]\nqemu = true\n\n[board.mf9]\nqemu = true\n",
        &[],
    );
    assert!(!out.status.success());
    assert!(text.contains("bench.toml:6:1: board mf9 is not a board of scenario servo-move-seed (its boards: mf1, mf3)"), "{text}");
}

#[test]
fn a_board_left_off_the_bench_is_named_with_the_fix() {
    let (out, text) = run_bench("[board.mf1]\nqemu = true\n", &[]);
    assert!(!out.status.success());
    assert!(
        text.contains("has board mf3, which the bench file does not place: add `[board.mf3]`"),
        "{text}"
    );
}

#[test]
fn a_missing_adapter_is_named_with_its_board_and_the_fix() {
    let (out, text) = run_bench(
        "[board.mf1]\nport = \"/dev/rig-test-no-such-adapter\"\n[board.mf3]\nport = \"/dev/rig-test-no-such-adapter\"\n",
        &[],
    );
    assert!(!out.status.success());
    assert!(text.contains("board mf1: /dev/rig-test-no-such-adapter: no such serial port (plugged in? `ls /dev/serial/by-id/` lists the adapters)"), "{text}");
}

#[test]
fn the_lockstep_quantum_has_no_meaning_on_the_bench() {
    let (out, text) = run_bench("[board.mf1]\nqemu = true\n", &["--quantum-us", "20"]);
    assert!(!out.status.success());
    assert!(text.contains("cannot be used with"), "{text}");
}
