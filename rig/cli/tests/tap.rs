//! `rig tap` from another process prints the live decoded bus of a running scenario (over
//! the run's iceoryx2 wire service), then leaves when told how many frames it wants.
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

fn repo() -> std::path::PathBuf {
    std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..")
}

#[test]
fn tap_prints_the_live_bus_of_a_running_scenario() {
    let dir = tempfile::tempdir().unwrap();
    // The seed scenario under a name of its own, longer, so that the tap has time to join.
    let seed = std::fs::read_to_string(repo().join("specs/servo-move-seed.toml")).unwrap();
    let spec = dir.path().join("tap-probe.toml");
    std::fs::write(
        &spec,
        seed.replace("name = \"servo-move-seed\"", "name = \"tap-probe\"")
            .replace("duration_ms = 2000", "duration_ms = 4000"),
    )
    .unwrap();
    let mut run = Command::new(env!("CARGO_BIN_EXE_rig"))
        .arg("run")
        .arg(&spec)
        .arg("--out")
        .arg(dir.path().join("out"))
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .expect("rig run starts");

    let deadline = Instant::now() + Duration::from_secs(20);
    let output = loop {
        let tap = Command::new(env!("CARGO_BIN_EXE_rig"))
            .args(["tap", "--run", "tap-probe", "--frames", "12"])
            .output()
            .expect("rig tap runs");
        if tap.status.success() {
            break String::from_utf8_lossy(&tap.stdout).to_string();
        }
        // The run is not announced yet (QEMU still booting): try again.
        assert!(
            Instant::now() < deadline,
            "rig tap never joined: {}",
            String::from_utf8_lossy(&tap.stderr)
        );
        std::thread::sleep(Duration::from_millis(100));
    };
    let status = run.wait().expect("rig run ends");

    let lines: Vec<&str> = output.lines().collect();
    assert_eq!(lines.len(), 12, "{output}");
    assert!(
        lines
            .iter()
            .any(|l| l.contains("ia") && l.contains("Poll budget=8")),
        "{output}"
    );
    assert!(
        lines.iter().any(|l| l.contains("NothingToSend")),
        "{output}"
    );
    assert!(status.success(), "the tapped run still passes");
}
