//! The servo scenario end to end: two MF boards in QEMU on the emulated bus, the emulated IA,
//! the servo models; the run is held against its golden trace and its expectations, repeated,
//! and driven with bad input (a board that never answers, garbage on the bus).
//!
//! The golden trace lives beside its spec, `specs/golden/servo-move-seed.snap`; regenerate
//! it with `just bless` (`INSTA_UPDATE=always`), review it with `cargo insta review`.
use std::path::{Path, PathBuf};

use hil_suites::repo_root;
use rig_scenario::{Report, RunOptions, Scenario};

fn firmware_dir() -> PathBuf {
    let dir = repo_root().join("firmware/target/thumbv7m-none-eabi/release");
    assert!(
        dir.join("mf").exists(),
        "no MF image in {}: run `just firmware` first",
        dir.display()
    );
    dir
}

fn run(scenario: &Scenario, out: &Path) -> Report {
    let opts = RunOptions {
        out_dir: out.to_path_buf(),
        firmware_dir: firmware_dir(),
        progress: false,
        interrupt: None,
        pin_cpus: false,
    };
    rig_scenario::run(scenario, &opts)
        .unwrap_or_else(|e| panic!("the run could not be carried out: {e}"))
}

fn explain(report: &Report) -> String {
    rig_scenario::report::summary(report)
}

fn golden(out: &Path) -> String {
    std::fs::read_to_string(out.join("golden.txt")).expect("golden.txt written")
}

fn load_spec(dir: &Path, name: &str, text: &str) -> Scenario {
    let path = dir.join(format!("{name}.toml"));
    std::fs::write(&path, text).expect("write the spec");
    Scenario::load(&path).unwrap_or_else(|e| panic!("{e}"))
}

/// Three runs of the seed scenario: each passes every expectation, and each decoded frame
/// sequence equals the blessed golden trace (so they also equal each other).
#[test]
fn seed_scenario_passes_and_repeats_its_golden_trace() {
    let scenario = Scenario::load(&repo_root().join("specs/servo-move-seed.toml")).unwrap();
    let tmp = tempfile::tempdir().unwrap();
    for k in 1..=3 {
        let out = tmp.path().join(format!("run-{k}"));
        let report = run(&scenario, &out);
        assert!(report.passed, "run {k}:\n{}", explain(&report));
        for (node, l) in &report.latency {
            assert!(l.count > 100, "{node}: only {} answers measured", l.count);
            assert!(l.max_us < 500.0, "{node}: latency {} µs", l.max_us);
        }
        insta::with_settings!({
            snapshot_path => repo_root().join("specs/golden"),
            prepend_module_to_snapshot => false,
            description => "decoded frame sequence of specs/servo-move-seed.toml",
        }, {
            insta::assert_snapshot!("servo-move-seed", golden(&out));
        });
    }
}

const TWO_BOARDS: &str = r#"
[bus]
baud = 1_000_000

[[node]]
kind = "qemu"
name = "mf1"
firmware = "mf"
address = 1

[[node]]
kind = "qemu"
name = "mf3"
firmware = "mf"
address = 3

[[servo]]
id = 12
type = "pwm"
initial = 15000

[[servo]]
id = 38
type = "ax12"
initial = 800
"#;

/// The IA also polls address 5, where no board is: discovery reports it absent, every poll to
/// it is a timeout, and the run goes on: the other boards answer and the move happens.
#[test]
fn a_board_that_never_answers_is_reported_and_the_run_goes_on() {
    let tmp = tempfile::tempdir().unwrap();
    let spec = format!(
        r#"name = "absent-board"
description = "the IA polls a board that is not there"
duration_ms = 800
{TWO_BOARDS}
[[node]]
kind = "emulated-ia"
name = "ia"
poll = [1, 5, 3]
poll_period_ms = 15
answer_timeout_ms = 20
discovery_ms = 200

[[stimulus]]
at_ms = 100
move_servos = {{ time_ms = 400, servos = [[12, 13000, 0], [38, 500, 0]] }}

[[expect]]
kind = "arrival"
stimulus = 0
position_tolerance = 5
tolerance_pct = 5.0
spread_ms = 20.0

[[expect]]
kind = "no-bus-errors"
"#
    );
    let scenario = load_spec(tmp.path(), "absent", &spec);
    let report = run(&scenario, &tmp.path().join("out"));
    let b = &report.bus;
    assert_eq!(b.absent, vec![5], "{}", explain(&report));
    let polls_to_5 = b.polls / 3;
    assert!(polls_to_5 >= 10, "{b:?}");
    let timeouts = |a: u8| b.timeouts_by_address.get(&a).copied().unwrap_or(0);
    assert!(
        timeouts(5) >= polls_to_5 - 1,
        "every poll to 5 times out: {b:?}"
    );
    // The boards that are there keep answering (one host hiccup tolerated).
    assert!(timeouts(1) + timeouts(3) <= 1, "{b:?}");
    // The timeouts fail the bus assertion, and only that one.
    let failed: Vec<&str> = report
        .assertions
        .iter()
        .filter(|a| !a.passed)
        .map(|a| a.name.as_str())
        .collect();
    assert_eq!(
        failed,
        ["no answer timeouts on the bus"],
        "{}",
        explain(&report)
    );
    assert!(!report.passed);
}

/// The IA puts garbage on the bus (a frame with a bad CRC, then random bytes): the trace
/// shows it as errors, it is counted, and the boards keep answering every poll.
#[test]
fn garbage_on_the_bus_is_counted_traced_and_survived() {
    let tmp = tempfile::tempdir().unwrap();
    let spec = format!(
        r#"name = "bus-garbage"
description = "garbage between the polls"
duration_ms = 600
{TWO_BOARDS}
[[node]]
kind = "emulated-ia"
name = "ia"
poll = [1, 3]
poll_period_ms = 10
answer_timeout_ms = 20

[[stimulus]]
at_ms = 100
raw = "A5 51 01 00 10 00 BA D0"

[[stimulus]]
at_ms = 200
raw = "00 FF 13 37 A5 A5 51 42 FF FF FF FF 00 00 A5"

[[stimulus]]
at_ms = 300
move_servos = {{ time_ms = 200, servos = [[12, 14000, 0]] }}

[[expect]]
kind = "arrival"
stimulus = 2
position_tolerance = 5
tolerance_pct = 5.0
spread_ms = 20.0

[[expect]]
kind = "latency"
node = "mf1"
max_us = 500.0
"#
    );
    let scenario = load_spec(tmp.path(), "garbage", &spec);
    let out = tmp.path().join("out");
    let report = run(&scenario, &out);
    assert!(report.bus.decode_errors >= 2, "{}", explain(&report));
    assert_eq!(report.bus.timeouts, 0, "{}", explain(&report));
    assert!(report.passed, "{}", explain(&report));
    let golden = golden(&out);
    assert!(golden.contains("ia ERROR"), "{golden}");
    // Every byte the IA drove is in the byte trace, the garbage included, in order.
    let trace = std::fs::read_to_string(out.join("trace.jsonl")).unwrap();
    let ia: Vec<u8> = trace
        .lines()
        .map(|l| serde_json::from_str::<serde_json::Value>(l).unwrap())
        .filter(|v| v["node"] == "ia")
        .map(|v| v["byte"].as_u64().unwrap() as u8)
        .collect();
    for raw in [&scenario.stimuli[0], &scenario.stimuli[1]] {
        let garbage = raw.raw_bytes().unwrap().unwrap();
        assert!(
            ia.windows(garbage.len()).any(|w| w == garbage),
            "{garbage:02x?} not in the IA's bytes"
        );
    }
}
