//! The rig measures what a logic analyser would see, and survives boards that die or hang.
//!
//! - A test MF image (`mf` with feature `test-answer-delay`, built by `just firmware-test`)
//!   holds each answer back after taking its own timestamp: its self-reported latency stays at
//!   ~19 µs while the wire shows the delay. 300 µs more passes the seed's 500 µs budget with
//!   about 300 µs more reported; 600 µs fails it with the figure in the report.
//! - A QEMU board killed mid-run is reported as dead at its virtual time; one that stops
//!   reaching the barrier (SIGSTOP) is reported stuck after the wall-clock limit. The rest of
//!   the run is recorded and nothing is left behind.
use run_format::clock::us;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

use hil_suites::{repo_root, run};
use rig_scenario::{Fate, Report, Scenario};

fn delay_image() -> PathBuf {
    let p = repo_root().join("firmware/target/test-delay/thumbv7m-none-eabi/release/mf");
    assert!(
        p.exists(),
        "no test MF image at {}: run `just firmware-test` first",
        p.display()
    );
    p
}

/// The seed scenario with its text changed by `edit`, cut to `duration_ms`.
fn seed_with(edit: impl Fn(String) -> String, duration_ms: u64, dir: &Path) -> Scenario {
    let text = std::fs::read_to_string(repo_root().join("specs/servo-move-seed.toml")).unwrap();
    let text = edit(text).replace(
        "duration_ms = 2000",
        &format!("duration_ms = {duration_ms}"),
    );
    let path = dir.join("spec.toml");
    std::fs::write(&path, text).unwrap();
    Scenario::load(&path).unwrap_or_else(|e| panic!("{e}"))
}

fn delayed(delay_us: u64, duration_ms: u64, dir: &Path) -> Report {
    let image = delay_image();
    let scenario = seed_with(
        |t| {
            t.replace(
                "firmware = \"mf\"",
                &format!(
                    "firmware = \"{}\"\njumpers = {}",
                    image.display(),
                    delay_us / 10
                ),
            )
        },
        duration_ms,
        dir,
    );
    run(&scenario, &dir.join("out"), |_| {})
}

fn latency_assertion(report: &Report, node: &str) -> (bool, f64) {
    let a = report
        .assertions
        .iter()
        .find(|a| a.name.starts_with(&format!("{node}: answer latency")))
        .expect("a latency assertion");
    assert_eq!(a.unit, run_format::report::NS, "{a:?}");
    // Whole ns of the run's clock; the tests think in µs.
    (
        a.passed,
        a.measured.as_f64().expect("a measured figure") / 1e3,
    )
}

#[test]
fn an_answer_held_back_300_us_passes_with_300_us_more_on_the_wire() {
    let tmp = tempfile::tempdir().unwrap();
    let report = delayed(300, 1500, tmp.path());
    for node in ["mf1", "mf3"] {
        let wire = &report.latency[node];
        let own = &report.firmware_latency[node];
        assert!(
            (us(wire.median_ns) - us(own.median_ns) - 300.0).abs() < 15.0,
            "{node}: wire {} µs, board {} µs",
            us(wire.median_ns),
            us(own.median_ns)
        );
        assert!(
            us(own.median_ns) < 50.0,
            "the board does not see its own delay"
        );
        let (passed, measured) = latency_assertion(&report, node);
        assert!(passed && measured > 300.0 && measured < 500.0, "{measured}");
    }
    assert!(report.passed, "{}", rig_scenario::report::summary(&report));
}

#[test]
fn an_answer_held_back_600_us_fails_the_latency_budget_with_the_figure() {
    let tmp = tempfile::tempdir().unwrap();
    let report = delayed(600, 400, tmp.path());
    assert!(!report.passed);
    for node in ["mf1", "mf3"] {
        let (passed, measured) = latency_assertion(&report, node);
        assert!(!passed, "{node} passed with {measured} µs");
        // Every answer is 600 µs later on the wire than the board's own figure says.
        let wire = &report.latency[node];
        let own = &report.firmware_latency[node];
        assert!(
            (us(wire.median_ns) - us(own.median_ns) - 600.0).abs() < 15.0,
            "{node}: wire {} µs, board {} µs",
            us(wire.median_ns),
            us(own.median_ns)
        );
        assert!(
            measured >= us(wire.median_ns),
            "the limit is held on the worst answer"
        );
        // The board's own figure would have passed.
        assert!(us(own.max_ns) < 50.0);
    }
    let json = std::fs::read_to_string(tmp.path().join("out/report.json")).unwrap();
    assert!(json.contains("\"clock\": \"virtual\""), "{json}");
}

/// The pid of the QEMU whose run directory is named for `node` (`rig-<node>-XXXXXX`).
fn qemu_of(node: &str) -> Option<i32> {
    let needle = format!("/rig-{node}-");
    std::fs::read_dir("/proc").ok()?.flatten().find_map(|e| {
        let pid: i32 = e.file_name().to_str()?.parse().ok()?;
        let cmd = std::fs::read(e.path().join("cmdline")).ok()?;
        let cmd = String::from_utf8_lossy(&cmd);
        (cmd.starts_with("qemu-system-arm") || cmd.contains("/qemu-system-arm"))
            .then_some(())
            .filter(|_| cmd.contains(&needle))
            .map(|_| pid)
    })
}

/// A progress observer that sends `signal` to the QEMU of `node` once the scenario has run
/// 200 ms of virtual time; the flag says whether it did.
fn signal_when_running(node: String, signal: i32) -> (rig_scenario::Observer, Arc<AtomicBool>) {
    let sent = Arc::new(AtomicBool::new(false));
    let flag = sent.clone();
    let observer: rig_scenario::Observer = Arc::new(move |p: &rig_scenario::RunProgress| {
        if !p.started || p.elapsed_ms < 200 || flag.load(Ordering::Relaxed) {
            return;
        }
        if let Some(pid) = qemu_of(&node) {
            // SAFETY: kill(2) on a pid we found.
            let ok = unsafe { libc::kill(pid, signal) } == 0;
            flag.store(ok, Ordering::Relaxed);
        }
    });
    (observer, sent)
}

fn fault_scenario(victim: &str, dir: &Path) -> Scenario {
    seed_with(
        |t| {
            t.replace("name = \"mf1\"", &format!("name = \"{victim}\""))
                .replace("node = \"mf1\"", &format!("node = \"{victim}\""))
        },
        1500,
        dir,
    )
}

fn assert_nothing_left(victim: &str) {
    assert!(qemu_of(victim).is_none(), "QEMU of {victim} left running");
    let left: Vec<_> = std::fs::read_dir(std::env::temp_dir())
        .unwrap()
        .flatten()
        .filter(|e| {
            e.file_name()
                .to_string_lossy()
                .starts_with(&format!("rig-{victim}-"))
        })
        .collect();
    assert!(left.is_empty(), "run directories left: {left:?}");
}

#[test]
fn a_board_killed_mid_run_is_reported_dead_and_the_run_goes_on() {
    let victim = format!("victim{}", std::process::id());
    let tmp = tempfile::tempdir().unwrap();
    let scenario = fault_scenario(&victim, tmp.path());
    let (observer, killed) = signal_when_running(victim.clone(), libc::SIGKILL);
    let report = run(&scenario, &tmp.path().join("out"), |o| {
        o.observer = Some(observer)
    });
    assert!(
        killed.load(Ordering::Relaxed),
        "the QEMU of {victim} was found and killed"
    );
    let fate = report
        .faults
        .get(&victim)
        .unwrap_or_else(|| panic!("{report:#?}"));
    let Fate::Died { at_ns, .. } = fate else {
        panic!("{fate:?}")
    };
    let at_ms = run_format::clock::ms(*at_ns);
    assert!(at_ms > 0.0 && at_ms < 2_500.0, "{at_ms}");
    assert!(!report.passed);
    // The other board kept answering after the death; everything was written.
    let frames = std::fs::read_to_string(tmp.path().join("out/frames.jsonl")).unwrap();
    let last_mf3 = frames
        .lines()
        .rfind(|l| l.contains("\"node\":\"mf3\""))
        .map(|l| {
            serde_json::from_str::<run_format::Frame>(l)
                .unwrap()
                .start_ns
        })
        .expect("mf3 answered");
    assert!(*at_ns < last_mf3, "mf3's last answer at {last_mf3} ns");
    assert!(report.bus.timeouts > 0, "polls to the dead board time out");
    assert_nothing_left(&victim);
}

#[test]
fn a_board_that_stops_reaching_the_barrier_is_reported_stuck() {
    let victim = format!("frozen{}", std::process::id());
    let tmp = tempfile::tempdir().unwrap();
    let scenario = fault_scenario(&victim, tmp.path());
    let (observer, stopped) = signal_when_running(victim.clone(), libc::SIGSTOP);
    let started = Instant::now();
    let report = run(&scenario, &tmp.path().join("out"), |o| {
        o.stuck_after = Duration::from_secs(2);
        o.observer = Some(observer);
    });
    assert!(stopped.load(Ordering::Relaxed));
    let fate = report
        .faults
        .get(&victim)
        .unwrap_or_else(|| panic!("{report:#?}"));
    let Fate::Stuck { waited_ns, .. } = fate else {
        panic!("{fate:?}")
    };
    let waited_s = run_format::clock::s(*waited_ns);
    assert!((2.0..5.0).contains(&waited_s), "{waited_s}");
    assert!(started.elapsed() < Duration::from_secs(60));
    assert!(report.latency.contains_key("mf3"));
    assert_nothing_left(&victim);
}
