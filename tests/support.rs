//! Shared helpers of the integration suites: where the firmware images are, and what the
//! firmware workspace says its version is.
use std::path::{Path, PathBuf};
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

/// The QEMU images' directory (panics with the fix when the MF image is not built).
pub fn firmware_dir() -> PathBuf {
    let dir = repo_root().join("firmware/target/thumbv7m-none-eabi/release");
    assert!(
        dir.join("mf").exists(),
        "no MF image in {}: run `just firmware` first",
        dir.display()
    );
    dir
}

/// `specs/<name>.toml`.
pub fn spec(name: &str) -> rig_scenario::Scenario {
    let path = repo_root().join("specs").join(format!("{name}.toml"));
    rig_scenario::Scenario::load(&path).unwrap_or_else(|e| panic!("{e}"))
}

/// Runs `scenario` into `out` with the default options as `tune` changes them; panics when
/// the run cannot be carried out.
pub fn run(
    scenario: &rig_scenario::Scenario,
    out: &std::path::Path,
    tune: impl FnOnce(&mut rig_scenario::RunOptions),
) -> rig_scenario::Report {
    let mut opts = rig_scenario::RunOptions::new(out, firmware_dir());
    tune(&mut opts);
    let report = rig_scenario::run(scenario, &opts)
        .unwrap_or_else(|e| panic!("the run could not be carried out: {e}"));
    write_junit(scenario, out);
    report
}

/// Where the suites' scenario runs leave their JUnit XML, one file per run: `hil-junit/` in
/// the cargo target directory (beside nextest's own `nextest/default/junit.xml`).
pub fn junit_dir() -> PathBuf {
    // The test binary is `<target>/<profile>/deps/<name>-<hash>`.
    std::env::current_exe()
        .ok()
        .and_then(|exe| exe.ancestors().nth(3).map(|t| t.to_path_buf()))
        .unwrap_or_else(|| repo_root().join("target"))
        .join("hil-junit")
}

/// Writes the JUnit XML of the run in `out` (one test case per expectation, the measured value
/// and the limit in each failure) to `junit_dir()/<test>-<scenario>-<n>.xml`, so CI viewers
/// show the suites' scenarios as `rig run --junit` shows a run.
fn write_junit(scenario: &rig_scenario::Scenario, out: &std::path::Path) {
    static RUNS: std::sync::atomic::AtomicUsize = std::sync::atomic::AtomicUsize::new(0);
    let n = RUNS.fetch_add(1, std::sync::atomic::Ordering::Relaxed) + 1;
    let thread = std::thread::current();
    let test = match thread.name() {
        Some(name) if name != "main" => name.replace("::", "-"),
        _ => format!("pid{}", std::process::id()),
    };
    let dir = junit_dir();
    let file = dir.join(format!("{test}-{}-{n}.xml", scenario.name));
    let written = std::fs::create_dir_all(&dir)
        .map_err(|e| e.to_string())
        .and_then(|()| rig_reports::junit::write(&[out], &file).map_err(|e| e.to_string()));
    if let Err(e) = written {
        panic!("writing the run's JUnit XML to {}: {e}", file.display());
    }
    *LAST_JUNIT.lock().unwrap() = Some(file);
}

static LAST_JUNIT: std::sync::Mutex<Option<PathBuf>> = std::sync::Mutex::new(None);

/// The JUnit XML file of this test's last [`run`].
pub fn last_junit() -> Option<PathBuf> {
    LAST_JUNIT.lock().unwrap().clone()
}

/// `n` threads spinning until the returned guard is dropped: a loaded host.
pub fn burn_cpus(n: usize) -> impl Drop {
    struct Burner(
        Arc<std::sync::atomic::AtomicBool>,
        Vec<std::thread::JoinHandle<()>>,
    );
    impl Drop for Burner {
        fn drop(&mut self) {
            self.0.store(true, std::sync::atomic::Ordering::Relaxed);
            for t in self.1.drain(..) {
                let _ = t.join();
            }
        }
    }
    let stop = Arc::new(std::sync::atomic::AtomicBool::new(false));
    let threads = (0..n)
        .map(|_| {
            let stop = stop.clone();
            std::thread::spawn(move || {
                let mut x = 0u64;
                while !stop.load(std::sync::atomic::Ordering::Relaxed) {
                    x = std::hint::black_box(x.wrapping_mul(6364136223846793005).wrapping_add(1));
                }
            })
        })
        .collect();
    Burner(stop, threads)
}

/// A golden trace's frames, without what the host clock changes: each answer's `(+N µs)`
/// and how often a block of lines repeats. The golden file's repeat markers are expanded,
/// then every run of a repeated block (up to 16 lines) is kept once.
pub fn frames_only(golden: &str) -> Vec<String> {
    let mut lines: Vec<String> = Vec::new();
    for l in golden.lines().filter(|l| !l.trim().is_empty()) {
        // `  (the 4 lines above: 30 times in all)` / `  (the line above: 3 times in all)`
        if let Some(rest) = l.trim().strip_prefix("(the ") {
            let n = if rest.starts_with("line above") {
                1
            } else {
                rest.split(' ')
                    .next()
                    .and_then(|n| n.parse().ok())
                    .expect("a block size")
            };
            let times: usize = rest
                .rsplit_once(": ")
                .and_then(|(_, t)| t.split(' ').next())
                .and_then(|t| t.parse().ok())
                .expect("a repeat count");
            let block = lines[lines.len() - n..].to_vec();
            for _ in 1..times {
                lines.extend(block.iter().cloned());
            }
            continue;
        }
        lines.push(l.split("  (+").next().unwrap_or(l).to_string());
    }
    let mut out: Vec<String> = Vec::new();
    let mut i = 0;
    while i < lines.len() {
        let mut step = 1;
        for block in 1..=16 {
            let mut reps = 1;
            while i + (reps + 1) * block <= lines.len()
                && lines[i..i + block] == lines[i + reps * block..i + (reps + 1) * block]
            {
                reps += 1;
            }
            if reps > 1 {
                out.extend(lines[i..i + block].iter().cloned());
                step = reps * block;
                break;
            }
        }
        if step == 1 {
            out.push(lines[i].clone());
        }
        i += step;
    }
    out
}

/// The body of an insta snapshot (after its front matter).
pub fn snapshot_body(path: &Path) -> String {
    let text = std::fs::read_to_string(path).expect("the golden trace");
    text.splitn(3, "---\n")
        .nth(2)
        .expect("front matter")
        .to_string()
}

/// What a run tells people (its summary), for assertion messages.
pub fn explain(report: &rig_scenario::Report) -> String {
    rig_scenario::report::summary(report)
}

/// The text of `file` in run directory `out`.
pub fn read_run(out: &Path, file: &str) -> String {
    std::fs::read_to_string(out.join(file)).unwrap_or_else(|e| panic!("{file}: {e}"))
}

/// Holds `out`'s decoded frame sequence against `specs/golden/<name>.snap` (`just bless`
/// regenerates it).
pub fn assert_golden(name: &str, out: &Path) {
    insta::with_settings!({
        snapshot_path => repo_root().join("specs/golden"),
        prepend_module_to_snapshot => false,
        description => format!("decoded frame sequence of specs/{name}.toml, each answer with its latency on the wire"),
    }, {
        insta::assert_snapshot!(name, read_run(out, "golden.txt"));
    });
}
