//! The servo scenario end to end: two MF boards in QEMU on the emulated bus, the emulated IA,
//! the servo models; the run is held against its golden trace and its expectations, repeated,
//! and driven with bad input (a board that never answers, garbage on the bus).
//!
//! The golden traces live beside their specs, `specs/golden/<scenario>.snap`; regenerate
//! them with `just bless` (`INSTA_UPDATE=always`), review them with `cargo insta review`.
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
        observer: None,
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

fn spec(name: &str) -> Scenario {
    let path = repo_root().join("specs").join(format!("{name}.toml"));
    Scenario::load(&path).unwrap_or_else(|e| panic!("{e}"))
}

/// Holds `out`'s decoded frame sequence against `specs/golden/<name>.snap`.
fn assert_golden(name: &str, out: &Path) {
    insta::with_settings!({
        snapshot_path => repo_root().join("specs/golden"),
        prepend_module_to_snapshot => false,
        description => format!("decoded frame sequence of specs/{name}.toml"),
    }, {
        insta::assert_snapshot!(name, golden(out));
    });
}

/// Three runs of the seed scenario: each passes every expectation, and each decoded frame
/// sequence equals the blessed golden trace (so they also equal each other).
#[test]
fn seed_scenario_passes_and_repeats_its_golden_trace() {
    let scenario = spec("servo-move-seed");
    let tmp = tempfile::tempdir().unwrap();
    for k in 1..=3 {
        let out = tmp.path().join(format!("run-{k}"));
        let report = run(&scenario, &out);
        assert!(report.passed, "run {k}:\n{}", explain(&report));
        for (node, l) in &report.latency {
            assert!(l.count > 100, "{node}: only {} answers measured", l.count);
            assert!(l.max_us < 500.0, "{node}: latency {} µs", l.max_us);
        }
        assert_golden("servo-move-seed", &out);
    }
}

/// `specs/absent-board.toml`: the IA also polls address 5, where no board is. Discovery
/// reports it absent, every poll to it is a timeout, and the run goes on: the other boards
/// answer and the move happens.
#[test]
fn a_board_that_never_answers_is_reported_and_the_run_goes_on() {
    let scenario = spec("absent-board");
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("out");
    let report = run(&scenario, &out);
    let b = &report.bus;
    assert_eq!(b.absent, vec![5], "{}", explain(&report));
    let polls_to_5 = b.polls / 3;
    assert!(polls_to_5 >= 10, "{b:?}");
    let timeouts = |a: u8| b.timeouts_by_address.get(&a).copied().unwrap_or(0);
    assert!(
        timeouts(5) >= polls_to_5 - 1,
        "every poll to 5 times out: {b:?}"
    );
    // The boards that are there keep answering, and the scenario's expectations hold.
    assert_eq!(timeouts(1) + timeouts(3), 0, "{b:?}");
    assert!(report.passed, "{}", explain(&report));
    assert_golden("absent-board", &out);
}

/// `specs/bus-garbage.toml`: the IA puts garbage on the bus (a frame with a bad CRC, then
/// random bytes). The trace shows it as errors, it is counted, and the boards keep answering
/// every poll.
#[test]
fn garbage_on_the_bus_is_counted_traced_and_survived() {
    let scenario = spec("bus-garbage");
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("out");
    let report = run(&scenario, &out);
    assert!(report.bus.decode_errors >= 2, "{}", explain(&report));
    assert_eq!(report.bus.timeouts, 0, "{}", explain(&report));
    assert!(report.passed, "{}", explain(&report));
    let golden = golden(&out);
    assert!(golden.contains("ia ERROR"), "{golden}");
    assert_golden("bus-garbage", &out);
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
