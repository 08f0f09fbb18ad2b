//! `rig record --port`: the bus captured from a pty as from a USB-RS485 adapter, decoded with
//! the firmware's protocol crate into the QEMU runs' files; stopped by Ctrl-C, or by the port
//! going away, with everything recorded until then written.
use std::io::Write;
use std::os::fd::AsRawFd;
use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use bus_protocol::instructions::Poll;
use bus_protocol::{Address, Frame};
use serialport::{SerialPort, TTYPort};

/// A poll from the IA to board 3, then 5 garbage bytes.
fn traffic() -> Vec<u8> {
    let mut buf = [0u8; bus_protocol::MAX_FRAME];
    let n = Frame::new(Address::IA, Address::new(3).unwrap(), Poll { budget: 1 })
        .encode(&mut buf)
        .unwrap();
    let mut bytes = buf[..n].to_vec();
    bytes.extend_from_slice(&[0x00, 0x13, 0x37, 0x42, 0x99]);
    bytes
}

/// Starts `rig record` on the pty's other end, waits until it holds the port, sends it
/// [`traffic`] and gives it time to read it; returns the pty's end, the child and what was sent.
fn start(out: &Path) -> (TTYPort, std::process::Child, Vec<u8>) {
    let (client, slave) = TTYPort::pair().unwrap();
    let path = slave.name().unwrap();
    drop(slave);
    // The child must not inherit our end of the pty, or closing it would not hang up.
    // SAFETY: setting a flag on our own descriptor.
    unsafe { libc::fcntl(client.as_raw_fd(), libc::F_SETFD, libc::FD_CLOEXEC) };
    let child = Command::new(env!("CARGO_BIN_EXE_rig"))
        .args(["record", "--port", &path, "--out"])
        .arg(out)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // It holds the port when the trace file exists.
    let deadline = Instant::now() + Duration::from_secs(10);
    while !out.join("trace.jsonl").exists() {
        assert!(Instant::now() < deadline, "rig record did not start");
        std::thread::sleep(Duration::from_millis(10));
    }
    let mut client = client;
    let sent = traffic();
    client.write_all(&sent).unwrap();
    std::thread::sleep(Duration::from_millis(200));
    (client, child, sent)
}

fn lines(path: &Path) -> Vec<serde_json::Value> {
    std::fs::read_to_string(path)
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect()
}

#[test]
fn a_recording_decodes_like_a_qemu_run_and_ctrl_c_keeps_it() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("rec");
    let (_client, child, sent) = start(&out);
    // SAFETY: signalling our own child.
    unsafe { libc::kill(child.id() as i32, libc::SIGINT) };
    let done = child.wait_with_output().unwrap();
    let stdout = String::from_utf8_lossy(&done.stdout);
    assert!(
        done.status.success(),
        "{}",
        String::from_utf8_lossy(&done.stderr)
    );
    assert!(
        stdout.contains(&format!("{} bytes, 1 frames", sent.len())),
        "{stdout}"
    );

    let trace = lines(&out.join("trace.jsonl"));
    let bytes: Vec<u8> = trace
        .iter()
        .map(|b| b["byte"].as_u64().unwrap() as u8)
        .collect();
    assert_eq!(bytes, sent, "every byte, in order");
    let times: Vec<u64> = trace
        .iter()
        .map(|b| b["end_ns"].as_u64().unwrap())
        .collect();
    assert!(times.windows(2).all(|w| w[1] > w[0]), "{times:?}");
    let frames = lines(&out.join("frames.jsonl"));
    assert_eq!(frames[0]["src"], 0);
    assert_eq!(frames[0]["dst"], 3);
    assert!(
        frames[0]["text"].as_str().unwrap().contains("Poll"),
        "{:?}",
        frames[0]
    );
    assert!(
        frames.iter().skip(1).all(|f| f["error"] == true),
        "{frames:?}"
    );
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("report.json")).unwrap()).unwrap();
    assert_eq!(report["clock"]["clock"], "host");
    for f in ["bus.vcd", "report.html", "golden.txt"] {
        assert!(out.join(f).exists(), "{f}");
    }
}

#[test]
fn a_port_that_goes_away_ends_the_recording_with_what_was_heard() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("rec");
    let (client, child, sent) = start(&out);
    drop(client); // The adapter is unplugged.
    let done = child.wait_with_output().unwrap();
    let stderr = String::from_utf8_lossy(&done.stderr);
    assert_eq!(done.status.code(), Some(2), "{stderr}");
    assert!(stderr.contains("went away"), "{stderr}");
    assert!(
        stderr.contains(&format!(
            "the {} bytes recorded until then are in",
            sent.len()
        )),
        "{stderr}"
    );
    assert_eq!(lines(&out.join("trace.jsonl")).len(), sent.len());
    assert!(out.join("frames.jsonl").exists() && out.join("bus.vcd").exists());
}

#[test]
fn a_directory_of_another_run_is_refused() {
    let tmp = tempfile::tempdir().unwrap();
    std::fs::write(tmp.path().join("servos.csv"), "t_us,id,position\n").unwrap();
    let (_client, slave) = TTYPort::pair().unwrap();
    let path = slave.name().unwrap();
    drop(slave);
    let out = Command::new(env!("CARGO_BIN_EXE_rig"))
        .args(["record", "--port", &path, "--out"])
        .arg(tmp.path())
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("holds another run (servos.csv)"), "{err}");
}

/// A capture from the bench (host clock, no scenario of its own) replays against QEMU boards
/// with `--spec`: its poll to board 3 goes out again and the comparison shows what board 3
/// answers now, beside what the capture heard after the poll.
#[test]
fn a_capture_replays_against_qemu_with_a_spec() {
    let tmp = tempfile::tempdir().unwrap();
    let rec = tmp.path().join("rec");
    let (_client, child, _sent) = start(&rec);
    // SAFETY: signalling our own child.
    unsafe { libc::kill(child.id() as i32, libc::SIGINT) };
    let done = child.wait_with_output().unwrap();
    assert!(
        done.status.success(),
        "{}",
        String::from_utf8_lossy(&done.stderr)
    );
    let spec = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../specs/servo-move-seed.toml");
    let out = tmp.path().join("replay");
    let replay = Command::new(env!("CARGO_BIN_EXE_rig"))
        .args(["replay"])
        .arg(&rec)
        .args(["--as", "ia", "--spec"])
        .arg(&spec)
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&replay.stdout).into_owned()
        + &String::from_utf8_lossy(&replay.stderr);
    assert!(!replay.status.success(), "the answers differ: {text}");
    let j: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("replay.json")).unwrap()).unwrap();
    assert_eq!(j["recorded_clock"], "host", "{j}");
    assert_eq!(j["replayed_clock"], "virtual", "{j}");
    assert_eq!(j["recorded_questions"], 1, "{j}");
    let d = &j["differences"][0];
    assert_eq!(d["question"], "0x00->0x03 Poll budget=1", "{j}");
    assert_eq!(d["replayed"][0], "0x03->0x00 NothingToSend", "{j}");
    assert!(
        d["recorded"]
            .as_array()
            .unwrap()
            .iter()
            .all(|r| r.as_str().unwrap().starts_with("ERROR")),
        "{j}"
    );
}
