//! Ctrl-C (SIGINT) during `rig run`: the rig stops its QEMU boards, writes what it recorded
//! with a report marked `interrupted`, exits non-zero, and leaves no process, run directory
//! or iceoryx2 run behind.
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

fn repo() -> std::path::PathBuf {
    std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// Processes whose command line mentions `needle`.
fn processes_mentioning(needle: &str) -> Vec<String> {
    let mut found = Vec::new();
    for entry in std::fs::read_dir("/proc").unwrap().flatten() {
        if let Ok(cmdline) = std::fs::read(entry.path().join("cmdline")) {
            let text = String::from_utf8_lossy(&cmdline).replace('\0', " ");
            if text.contains(needle) {
                found.push(text);
            }
        }
    }
    found
}

#[test]
fn ctrl_c_stops_the_boards_keeps_the_record_and_leaves_nothing_behind() {
    let tmp = tempfile::tempdir().unwrap();
    let private_tmp = tmp.path().join("tmp");
    std::fs::create_dir(&private_tmp).unwrap();
    let seed = std::fs::read_to_string(repo().join("specs/servo-move-seed.toml")).unwrap();
    let spec = tmp.path().join("interrupted.toml");
    std::fs::write(
        &spec,
        seed.replace("name = \"servo-move-seed\"", "name = \"interrupt-probe\"")
            .replace("duration_ms = 2000", "duration_ms = 60000"),
    )
    .unwrap();
    let out = tmp.path().join("out");
    let mut rig = Command::new(env!("CARGO_BIN_EXE_rig"))
        .arg("run")
        .arg(&spec)
        .arg("--out")
        .arg(&out)
        // QEMU run directories go here, so the test can see that they are removed.
        .env("TMPDIR", &private_tmp)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("rig run starts");

    // Wait until the boards run (QEMU processes whose run directory is in our TMPDIR).
    let needle = private_tmp.to_string_lossy().to_string();
    let deadline = Instant::now() + Duration::from_secs(20);
    while processes_mentioning(&needle).len() < 2 {
        assert!(Instant::now() < deadline, "the QEMU boards never started");
        std::thread::sleep(Duration::from_millis(50));
    }
    std::thread::sleep(Duration::from_millis(800));
    // SAFETY: sending a signal to our own child.
    unsafe { libc::kill(rig.id() as libc::pid_t, libc::SIGINT) };
    let started = Instant::now();
    let status = loop {
        if let Some(status) = rig.try_wait().unwrap() {
            break status;
        }
        assert!(
            started.elapsed() < Duration::from_secs(10),
            "rig did not stop after Ctrl-C"
        );
        std::thread::sleep(Duration::from_millis(20));
    };
    let output = rig.wait_with_output().unwrap();
    let stdout = String::from_utf8_lossy(&output.stdout);
    assert_eq!(status.code(), Some(1), "interrupted runs fail: {stdout}");
    assert!(stdout.contains("INTERRUPTED"), "{stdout}");

    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("report.json")).unwrap()).unwrap();
    assert_eq!(report["interrupted"], true);
    assert_eq!(report["passed"], false);
    let frames = std::fs::read_to_string(out.join("frames.jsonl")).unwrap();
    assert!(frames.lines().count() > 50, "what ran is recorded");
    assert!(out.join("logs/mf1.log").exists());

    assert!(
        processes_mentioning(&needle).is_empty(),
        "QEMU left running: {:?}",
        processes_mentioning(&needle)
    );
    let left: Vec<_> = std::fs::read_dir(&private_tmp).unwrap().flatten().collect();
    assert!(left.is_empty(), "run directories left: {left:?}");
    let runs = fabric::list_runs().unwrap();
    assert!(
        runs.iter().all(|r| r.run.as_str() != "interrupt-probe"),
        "the iceoryx2 run is still announced"
    );
}
