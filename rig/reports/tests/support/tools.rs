//! The tools nobody here wrote that some report tests check our outputs with, and how they are
//! found: on `PATH`. Shared by `build.rs` (which, outside CI, marks the tests of a missing tool
//! `#[ignore]` through the cfg `missing_<tool>`) and the tests (which, run anyway, fail with
//! [`Tool::missing`]: under CI, where `build.rs` ignores nothing, a missing tool is a failure).

use std::path::PathBuf;

/// One external tool.
pub struct Tool {
    /// The cfg `build.rs` sets when the tool is missing outside CI (`missing_sigrok`).
    pub cfg: &'static str,
    /// The executable's names, tried in order.
    pub names: &'static [&'static str],
    /// Why it is missing and how to get it: the tests' `ignore` reason (the same literal) and
    /// their failure message.
    pub missing: &'static str,
}

/// sigrok's command line: its UART decoder reads `bus.vcd` back.
pub const SIGROK: Tool = Tool {
    cfg: "missing_sigrok",
    names: &["sigrok-cli"],
    missing: "sigrok-cli is not installed: scripts/setup installs it (Debian package sigrok-cli)",
};

/// Headless Chromium: renders `report.html`.
pub const CHROMIUM: Tool = Tool {
    cfg: "missing_chromium",
    names: &["chromium", "chromium-browser"],
    missing: "chromium is not installed: scripts/setup installs it (Debian package chromium)",
};

/// Python's standard XML parser reads the JUnit XML back.
pub const PYTHON: Tool = Tool {
    cfg: "missing_python3",
    names: &["python3"],
    missing:
        "python3 is not installed: install the Debian package python3 (scripts/setup does not install it)",
};

/// Every tool, for `build.rs`.
pub const TOOLS: [Tool; 3] = [SIGROK, CHROMIUM, PYTHON];

impl Tool {
    /// The first of [`Tool::names`] that is an executable file in a directory of `PATH`.
    pub fn find(&self) -> Option<PathBuf> {
        let path = std::env::var_os("PATH")?;
        std::env::split_paths(&path)
            .flat_map(|dir| self.names.iter().map(move |name| dir.join(name)))
            .find(|candidate| is_executable(candidate))
    }
}

#[cfg(unix)]
fn is_executable(path: &std::path::Path) -> bool {
    use std::os::unix::fs::PermissionsExt as _;
    std::fs::metadata(path).is_ok_and(|m| m.is_file() && m.permissions().mode() & 0o111 != 0)
}

#[cfg(not(unix))]
fn is_executable(path: &std::path::Path) -> bool {
    path.is_file()
}
