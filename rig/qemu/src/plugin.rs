//! Finding the lockstep plugin and checking that QEMU can load it.
use std::path::{Path, PathBuf};
use std::process::Command;

use crate::board::QemuError;

/// File name of the plugin (`cargo build -p qemu-lockstep`).
pub const PLUGIN_FILE: &str = "libqemu_lockstep.so";
/// The oldest QEMU with TCG plugin API v4 (conditional callbacks, scoreboards, memory values).
pub const MIN_QEMU: (u32, u32) = (9, 2);

/// Where the lockstep plugin is: `$RIG_QEMU_PLUGIN`, else beside the running executable or
/// one directory up (cargo puts test binaries in `target/<profile>/deps`), else in this
/// workspace's `target/{release,debug}`.
pub fn find_plugin() -> Result<PathBuf, QemuError> {
    if let Some(p) = std::env::var_os("RIG_QEMU_PLUGIN") {
        let p = PathBuf::from(p);
        return if p.is_file() {
            Ok(p)
        } else {
            Err(QemuError::PluginMissing { looked: vec![p] })
        };
    }
    let mut looked = Vec::new();
    if let Ok(exe) = std::env::current_exe() {
        for dir in exe.ancestors().skip(1).take(2) {
            looked.push(dir.join(PLUGIN_FILE));
        }
    }
    let workspace = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    for profile in ["release", "debug"] {
        looked.push(workspace.join("target").join(profile).join(PLUGIN_FILE));
    }
    match looked.iter().find(|p| p.is_file()) {
        Some(p) => Ok(p.clone()),
        None => Err(QemuError::PluginMissing { looked }),
    }
}

/// Parses `QEMU emulator version 10.0.2 (...)`.
pub fn parse_version(text: &str) -> Option<(u32, u32)> {
    let rest = text.split("version ").nth(1)?;
    let mut parts = rest.split(|c: char| !c.is_ascii_digit());
    let major = parts.next()?.parse().ok()?;
    let minor = parts.next()?.parse().ok()?;
    Some((major, minor))
}

/// Checks that `qemu` is recent enough for the plugin (plugin API v4).
pub fn check_qemu(qemu: &Path) -> Result<(), QemuError> {
    let out = Command::new(qemu)
        .arg("--version")
        .output()
        .map_err(|source| QemuError::Io {
            what: format!("running {} --version", qemu.display()),
            source,
        })?;
    let text = String::from_utf8_lossy(&out.stdout);
    match parse_version(&text) {
        Some(v) if v >= MIN_QEMU => Ok(()),
        found => Err(QemuError::QemuTooOld {
            found: found.map_or_else(|| text.trim().to_string(), |(a, b)| format!("{a}.{b}")),
        }),
    }
}

/// Turns QEMU's start-up complaints about `-plugin` into an error that says what to install.
pub fn explain_plugin_failure(stderr: &str) -> Option<QemuError> {
    let s = stderr.to_ascii_lowercase();
    let unsupported = s.contains("plugin interface not enabled")
        || s.contains("invalid option")
        || (s.contains("plugin") && s.contains("version"));
    unsupported.then(|| QemuError::PluginRefused {
        stderr: stderr.trim().to_string(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn versions_parse_and_compare() {
        let v = parse_version("QEMU emulator version 10.0.2 (Debian 1:10.0.2+ds-2)\nCopyright");
        assert_eq!(v, Some((10, 0)));
        assert!(v.unwrap() >= MIN_QEMU);
        assert_eq!(parse_version("QEMU emulator version 7.2.15"), Some((7, 2)));
        assert!((7, 2) < MIN_QEMU);
        assert_eq!(parse_version("something else"), None);
    }

    #[test]
    fn an_old_qemus_refusal_says_what_to_install() {
        let e = explain_plugin_failure(
            "qemu-system-arm: Could not load plugin x.so: plugin needs API version 4, but this QEMU supports only a maximum version of 1",
        )
        .expect("recognised");
        assert!(e.to_string().contains("bookworm-backports"), "{e}");
        assert!(explain_plugin_failure("unrelated").is_none());
    }
}
