//! `rig ax12 --port`: served on a pty as on an adapter, answered, stopped by Ctrl-C with its
//! figures; a missing port is refused with the fix.
use std::io::{Read, Write};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use serialport::{SerialPort, TTYPort};

fn rig() -> Command {
    Command::new(env!("CARGO_BIN_EXE_rig"))
}

/// Kills the child if the test fails half-way.
struct Reap(Option<std::process::Child>);
impl Drop for Reap {
    fn drop(&mut self) {
        if let Some(mut c) = self.0.take() {
            let _ = c.kill();
            let _ = c.wait();
        }
    }
}

#[test]
fn serves_a_ping_and_stops_on_ctrl_c() {
    let (mut client, slave) = TTYPort::pair().unwrap();
    let path = slave.name().unwrap();
    drop(slave);
    client.set_timeout(Duration::from_millis(5)).unwrap();
    let child = rig()
        .args([
            "ax12",
            "--port",
            &path,
            "--ids",
            "7,8",
            "--position",
            "8=300",
        ])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut child = Reap(Some(child));
    // PING 7 until the server is up, then expect its status packet: FF FF 07 02 00 F6.
    let ping = [0xFF, 0xFF, 0x07, 0x02, 0x01, 0xF5];
    let deadline = Instant::now() + Duration::from_secs(10);
    let mut got = Vec::new();
    while got.len() < 6 && Instant::now() < deadline {
        // Until the server opens the port nobody holds the pty's other end: writes fail.
        let _ = client.write_all(&ping);
        let until = Instant::now() + Duration::from_millis(50);
        let mut buf = [0u8; 32];
        while Instant::now() < until && got.len() < 6 {
            if let Ok(n) = client.read(&mut buf) {
                got.extend_from_slice(&buf[..n]);
            }
        }
    }
    assert_eq!(
        &got[..6],
        &[0xFF, 0xFF, 0x07, 0x02, 0x00, 0xF6],
        "{got:02X?}"
    );

    let pid = child.0.as_ref().unwrap().id() as i32;
    // SAFETY: signalling our own child.
    unsafe { libc::kill(pid, libc::SIGINT) };
    let out = child.0.take().unwrap().wait_with_output().unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{stderr}");
    assert!(stderr.contains("serving AX-12 [7, 8]"), "{stderr}");
    assert!(stdout.contains("status packets"), "{stdout}");
    assert!(stdout.contains("servo 8: present position 300"), "{stdout}");
}

#[test]
fn a_missing_port_or_a_bad_position_is_refused() {
    let out = rig()
        .args(["ax12", "--port", "/dev/ttyUSB-not-here", "--ids", "7"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("/dev/ttyUSB-not-here: no such serial port"),
        "{err}"
    );

    let out = rig()
        .args([
            "ax12",
            "--port",
            "/dev/null",
            "--ids",
            "7",
            "--position",
            "9=100",
        ])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("servo 9 is not in --ids [7]"), "{err}");

    let out = rig()
        .args(["ax12", "--port", "/dev/null", "--ids", "7,8,7"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("servo 7 is listed twice"), "{err}");
}

#[test]
fn bench_list_shows_ports_that_exist() {
    let out = rig().args(["bench", "list"]).output().unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(text.starts_with("serial ports:\n"), "{text}");
    for line in text
        .lines()
        .skip(1)
        .filter(|l| l.trim_start().starts_with('/'))
    {
        let path = line.split_whitespace().next().unwrap();
        assert!(std::path::Path::new(path).exists(), "{line}");
    }
}
