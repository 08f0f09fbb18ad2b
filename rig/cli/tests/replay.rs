//! `rig replay`: the IA's side of a recorded run played against firmware in QEMU, the answers
//! compared question by question. Against the same firmware the replay answers exactly as
//! recorded (the virtual clock repeats); a slower firmware shows as a latency change, a board
//! at another address as questions answered otherwise; bad input is refused with the fix.
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn rig(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_rig"))
        .args(args)
        .output()
        .expect("rig runs")
}

fn text(o: &Output) -> String {
    format!(
        "{}{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    )
}

/// The seed scenario, shortened to 400 ms (the order goes out at 300 ms).
fn short_seed(dir: &Path, name: &str, edit: impl Fn(String) -> String) -> PathBuf {
    let seed = std::fs::read_to_string(repo().join("specs/servo-move-seed.toml")).unwrap();
    let spec = dir.join(format!("{name}.toml"));
    std::fs::write(
        &spec,
        edit(seed.replace("duration_ms = 2000", "duration_ms = 400")),
    )
    .unwrap();
    spec
}

/// `rig replay REC --as ia --out OUT` with `extra` arguments.
fn replay(rec: &Path, out: &Path, extra: &[&str]) -> Output {
    let mut args = vec![
        "replay",
        rec.to_str().unwrap(),
        "--as",
        "ia",
        "--out",
        out.to_str().unwrap(),
    ];
    args.extend_from_slice(extra);
    rig(&args)
}

fn replay_json(out: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(out.join("replay.json")).unwrap()).unwrap()
}

#[test]
fn a_replay_answers_as_recorded_and_names_what_changed() {
    let tmp = tempfile::tempdir().unwrap();
    let spec = short_seed(tmp.path(), "seed", |s| s);
    let rec = tmp.path().join("rec");
    // Too short for the servos to arrive (the run fails its expectations): the trace is what
    // counts here.
    let o = rig(&[
        "run",
        spec.to_str().unwrap(),
        "--out",
        rec.to_str().unwrap(),
    ]);
    assert!(rec.join("frames.jsonl").exists(), "{}", text(&o));
    assert!(
        rec.join("scenario.toml").exists(),
        "the run keeps its scenario"
    );

    // The same firmware: every question answered alike, no latency change.
    let same = tmp.path().join("same");
    let o = replay(&rec, &same, &[]);
    assert!(o.status.success(), "{}", text(&o));
    let j = replay_json(&same);
    assert_eq!(j["differences"].as_array().unwrap().len(), 0, "{j}");
    let questions = j["recorded_questions"].as_u64().unwrap();
    assert!(questions > 40, "{j}");
    assert_eq!(j["same"].as_u64(), Some(questions), "{j}");
    assert_eq!(j["max_latency_change_ns"].as_i64(), Some(0), "{j}");
    assert!(text(&o).contains(&format!(
        "{questions} of {questions} questions answered as recorded"
    )));

    // mf1 runs the test image that holds its answers back 50 µs: same answers, later.
    let delayed = repo().join("firmware/target/test-delay/thumbv7m-none-eabi/release/mf");
    assert!(delayed.exists(), "build it: just firmware-test");
    let slow = short_seed(tmp.path(), "slow", |s| {
        s.replacen(
            "name = \"mf1\"\nfirmware = \"mf\"",
            &format!(
                "name = \"mf1\"\nfirmware = \"{}\"\njumpers = 5",
                delayed.display()
            ),
            1,
        )
    });
    let out = tmp.path().join("slow-out");
    let o = replay(
        &rec,
        &out,
        &[
            "--spec",
            slow.to_str().unwrap(),
            "--max-latency-change-us",
            "10",
        ],
    );
    assert!(
        !o.status.success(),
        "a 50 µs change fails a 10 µs limit: {}",
        text(&o)
    );
    let j = replay_json(&out);
    assert_eq!(j["differences"].as_array().unwrap().len(), 0, "{j}");
    let change = j["max_latency_change_ns"].as_i64().unwrap();
    assert!((45_000..=60_000).contains(&change), "{change} ns");
    assert!(
        text(&o).contains("more than --max-latency-change-us 10"),
        "{}",
        text(&o)
    );

    // mf3 at address 4: its questions go unanswered.
    let moved = short_seed(tmp.path(), "moved", |s| {
        s.replace("address = 3", "address = 4")
            .replace("poll = [1, 3]", "poll = [1, 4]")
            .replace("[38, 125, 300]", "[48, 125, 300]")
            .replace("id = 36", "id = 46")
            .replace("id = 38", "id = 48")
    });
    let out = tmp.path().join("moved-out");
    let o = replay(&rec, &out, &["--spec", moved.to_str().unwrap()]);
    assert!(!o.status.success(), "{}", text(&o));
    let j = replay_json(&out);
    let diffs = j["differences"].as_array().unwrap();
    assert!(!diffs.is_empty(), "{j}");
    assert!(
        diffs
            .iter()
            .all(|d| d["question"].as_str().unwrap().contains("->0x03")
                && d["replayed"].as_array().unwrap().is_empty()),
        "{j}"
    );
    assert!(text(&o).contains("differ"), "{}", text(&o));
}

#[test]
fn bad_replays_are_refused_with_the_fix() {
    let tmp = tempfile::tempdir().unwrap();
    // No scenario.toml (a capture) and no --spec.
    let capture = tmp.path().join("capture");
    std::fs::create_dir(&capture).unwrap();
    std::fs::write(capture.join("frames.jsonl"), "").unwrap();
    let o = replay(&capture, &tmp.path().join("o"), &[]);
    assert!(!o.status.success());
    assert!(text(&o).contains("has no scenario.toml"), "{}", text(&o));
    assert!(text(&o).contains("give --spec SPEC"), "{}", text(&o));
    // The replay must not overwrite its recording.
    let o = replay(&capture, &capture, &[]);
    assert!(!o.status.success());
    assert!(
        text(&o).contains("the replay would overwrite it"),
        "{}",
        text(&o)
    );
    // A recording with nothing from the IA.
    let spec = repo().join("specs/servo-move-seed.toml");
    let o = replay(
        &capture,
        &tmp.path().join("o2"),
        &["--spec", spec.to_str().unwrap()],
    );
    assert!(!o.status.success());
    assert!(text(&o).contains("trace.jsonl"), "{}", text(&o));
}
