//! Shared helpers of the integration suites: where the firmware images are, and what the
//! firmware workspace says its version is.
use std::path::PathBuf;
use std::sync::Arc;
use std::time::{Duration, Instant};

use rig_qemu::{Firmware, LineSource, LogLine, QemuBoard};

/// The repository root.
pub fn repo_root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..")
}

/// The QEMU image of board `name` (`ia`, `mf`, `power`), loaded and checked. Panics with
/// the fix when it has not been built.
pub fn firmware(name: &str) -> Arc<Firmware> {
    let path = repo_root()
        .join("firmware/target/thumbv7m-none-eabi/release")
        .join(name);
    match Firmware::load(&path) {
        Ok(fw) => Arc::new(fw),
        Err(e) => panic!("{e}\n(the suites need the QEMU images: run `just firmware` first)"),
    }
}

/// The version in the firmware workspace's manifest, which the boards report at boot.
pub fn firmware_version() -> String {
    let manifest = std::fs::read_to_string(repo_root().join("firmware/Cargo.toml"))
        .expect("firmware/Cargo.toml");
    let value: toml::Value = manifest.parse().expect("firmware/Cargo.toml parses");
    value["workspace"]["package"]["version"]
        .as_str()
        .expect("workspace.package.version")
        .to_string()
}

/// Waits up to `timeout` for a firmware log line matching `pred`; returns it and every line
/// seen before it (for failure messages).
pub fn wait_for_line(
    board: &QemuBoard,
    timeout: Duration,
    pred: impl Fn(&LogLine) -> bool,
) -> (Option<LogLine>, Vec<LogLine>) {
    let deadline = Instant::now() + timeout;
    let mut seen = Vec::new();
    while let Some(left) = deadline.checked_duration_since(Instant::now()) {
        match board.logs().recv_timeout(left) {
            Ok(line) if line.source == LineSource::Firmware && pred(&line) => {
                return (Some(line), seen)
            }
            Ok(line) => seen.push(line),
            Err(_) => break,
        }
    }
    (None, seen)
}
