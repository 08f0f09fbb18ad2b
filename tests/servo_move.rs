//! The servo scenario end to end: two MF boards in QEMU in lockstep with the rig's one
//! virtual clock, the emulated IA, the servo models; the run is held against its golden trace
//! (which carries every answer's latency on the wire) and its expectations, repeated byte for
//! byte, with a loaded host, and driven with bad input (a board that never answers, garbage
//! on the bus).
//!
//! The golden traces live beside their specs, `specs/golden/<scenario>.snap`; regenerate
//! them with `just bless` (`INSTA_UPDATE=always`), review them with `cargo insta review`.
use std::path::Path;

use hil_suites::{assert_golden, burn_cpus, explain, last_junit, read_run, run, spec};
use rig_scenario::RunOptions;

fn golden(out: &Path) -> String {
    read_run(out, "golden.txt")
}

fn trace(out: &Path) -> Vec<u8> {
    std::fs::read(out.join("trace.jsonl")).expect("trace.jsonl written")
}

/// The seed scenario passes on the protocol's real timing (1 ms answer window, no timeout),
/// the boards sleeping in `wfi` between interrupts, the rig's latency on the wire agrees with
/// the boards' own figure, every byte reached its receivers within one character time, and a
/// second run beside a CPU-burning thread writes the same `trace.jsonl`, byte for byte.
#[test]
fn seed_scenario_passes_on_real_timing_and_repeats_byte_for_byte_on_a_loaded_host() {
    let scenario = spec("servo-move-seed");
    let tmp = tempfile::tempdir().unwrap();
    let first = tmp.path().join("run-1");
    let report = run(&scenario, &first, |_| {});
    assert!(report.passed, "{}", explain(&report));
    assert_eq!(report.bus.timeouts, 0, "{}", explain(&report));
    let c = &report.clock;
    assert_eq!(c.clock, Some(run_format::Clock::Virtual));
    assert_eq!(c.resolution_ns, Some(8));
    let late = c
        .delivery_error_max_ns
        .expect("the lockstep measures delivery");
    assert!(late <= 10_000, "a byte reached a board {late} ns late");
    // The boards idle in `wfi`, the plugin keeping the one clock across each sleep; the rig
    // leaves a sleeping board parked while its timer does not wake it.
    assert!(c.naps > 1_000, "the boards did not sleep: {c:?}");
    assert!(c.slept_ns > 1_000_000_000, "slept {} ns", c.slept_ns);
    assert_eq!(c.clock_slips, 0, "QEMU's clock and the plugin's parted");
    assert!(c.skipped > 0, "no sleeping board was left parked: {c:?}");
    assert_eq!(c.tx_dropped, 0);
    for (node, l) in &report.latency {
        assert_eq!(l.clock, run_format::Clock::Virtual);
        assert!(l.count > 100, "{node}: only {} answers measured", l.count);
        assert!(l.p99_ns < 500_000, "{node}: latency {} ns", l.p99_ns);
        let own = &report.firmware_latency[node];
        assert!(
            l.median_ns.abs_diff(own.median_ns) < 5_000,
            "{node}: the wire says {} ns, the board says {} ns",
            l.median_ns,
            own.median_ns
        );
    }
    assert_golden("servo-move-seed", &first);

    let second = tmp.path().join("run-2");
    let burner = burn_cpus(1);
    let again = run(&scenario, &second, |_| {});
    drop(burner);
    assert!(again.passed, "{}", explain(&again));
    assert!(
        trace(&first) == trace(&second),
        "trace.jsonl differs between two runs (the second beside a busy thread)"
    );
}

/// The lookahead (long steps while the bus is silent, sleeping boards left parked until they
/// wake) delivers exactly what the exact quantum does, every board crossing every barrier:
/// both runs write the same byte trace.
#[test]
fn long_steps_while_the_bus_is_silent_change_nothing() {
    let mut scenario = spec("servo-move-seed");
    scenario.duration_ms = 600;
    let tmp = tempfile::tempdir().unwrap();
    let (fast, exact) = (tmp.path().join("fast"), tmp.path().join("exact"));
    let a = run(&scenario, &fast, |_| {});
    let b = run(&scenario, &exact, |o: &mut RunOptions| {
        o.protocol_lookahead = false
    });
    assert!(
        a.clock.longest_step_ns > 10 * a.clock.quantum_ns.unwrap(),
        "{:?}",
        a.clock
    );
    assert_eq!(
        Some(b.clock.longest_step_ns),
        b.clock.quantum_ns,
        "{:?}",
        b.clock
    );
    assert!(b.clock.barriers > 5 * a.clock.barriers);
    assert_eq!(b.clock.skipped, 0, "{:?}", b.clock);
    assert!(a.clock.skipped > 0, "{:?}", a.clock);
    assert!(trace(&fast) == trace(&exact), "the byte traces differ");
}

/// The bus frames of a run, without their times: who said what, in order.
fn frames(out: &Path) -> Vec<(String, Vec<u64>)> {
    read_run(out, "frames.jsonl")
        .lines()
        .map(|l| {
            let v: serde_json::Value = serde_json::from_str(l).expect("a frame per line");
            let bytes = v["bytes"].as_array().expect("bytes");
            (
                v["node"].as_str().expect("node").to_string(),
                bytes.iter().map(|b| b.as_u64().expect("a byte")).collect(),
            )
        })
        .collect()
}

/// Boards sleeping in `wfi` (the rig's clock following each sleep, a sleeping board left
/// parked through the barriers) say the same things on the bus as boards that never sleep
/// (`--idle poll`): the same frames in the same order. The polling boards execute every idle
/// instruction; the sleeping ones nap, and the rig crosses fewer barriers with them.
#[test]
fn sleeping_boards_say_what_polling_boards_say() {
    let mut scenario = spec("servo-move-seed");
    scenario.duration_ms = 600;
    let tmp = tempfile::tempdir().unwrap();
    let (wfi, poll) = (tmp.path().join("wfi"), tmp.path().join("poll"));
    let a = run(&scenario, &wfi, |_| {});
    let b = run(&scenario, &poll, |o: &mut RunOptions| {
        o.idle = rig_scenario::run::Idle::Poll
    });
    // 600 ms: the move is still under way (its arrival is not judged here).
    assert_eq!((a.bus.timeouts, b.bus.timeouts), (0, 0));
    assert!(a.clock.naps > 0 && a.clock.skipped > 0, "{:?}", a.clock);
    assert_eq!(a.clock.clock_slips, 0, "{:?}", a.clock);
    assert_eq!((b.clock.wfi, b.clock.naps), (0, 0), "{:?}", b.clock);
    let (fa, fb) = (frames(&wfi), frames(&poll));
    assert!(fa.len() > 100, "{} frames", fa.len());
    assert_eq!(fa, fb, "the frames differ");
}

/// `specs/absent-board.toml`: the IA also polls address 5, where no board is. Discovery
/// reports it absent, every poll to it is a timeout, and the run goes on: the other boards
/// answer and the move happens.
#[test]
fn a_board_that_never_answers_is_reported_and_the_run_goes_on() {
    let scenario = spec("absent-board");
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("out");
    let report = run(&scenario, &out, |_| {});
    let b = &report.bus;
    assert_eq!(b.absent, vec![5], "{}", explain(&report));
    let polls_to_5 = b.polls / 3;
    assert!(polls_to_5 >= 10, "{b:?}");
    let timeouts = |a: u8| b.timeouts_by_address.get(&a).copied().unwrap_or(0);
    // Polls go round 1, 5, 3: address 5 gets a third of them, give or take the last round.
    assert!(
        (polls_to_5..=polls_to_5 + 1).contains(&timeouts(5)),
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
    let report = run(&scenario, &out, |_| {});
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
        .filter(|v| v["wire"] == "bus" && v["node"] == "ia")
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

/// The AX-12 buses and the I/O links are traced like the bus, on the same clock.
#[test]
fn every_line_is_traced_on_the_one_clock() {
    let mut scenario = spec("servo-move-seed");
    scenario.duration_ms = 600;
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("out");
    let report = run(&scenario, &out, |_| {});
    let names: Vec<&str> = report.lines.iter().map(|l| l.name.as_str()).collect();
    assert_eq!(
        names,
        ["bus", "ax12:mf1", "link:mf1", "ax12:mf3", "link:mf3"]
    );
    assert!(
        report.lines.iter().all(|l| l.chars > 0),
        "{:?}",
        report.lines
    );
    // The link carried the Hello, the straps and the PWM outputs; every line's bytes are in
    // trace.jsonl with wire times one character (10 µs at 1 Mbaud) long.
    let text = std::fs::read_to_string(out.join("trace.jsonl")).unwrap();
    let rows: Vec<serde_json::Value> = text
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    for wire in names {
        let mine: Vec<_> = rows.iter().filter(|r| r["wire"] == wire).collect();
        assert!(!mine.is_empty(), "no byte of {wire}");
        for r in mine {
            let d = r["end_ns"].as_u64().unwrap() - r["start_ns"].as_u64().unwrap();
            assert_eq!(d, 10_000, "{wire}: a character lasted {d} ns");
        }
    }
}

/// `specs/servo-move-twice.toml`: two orders move servo 10 in turn. Each order's arrival is
/// judged until the next order that moves the servo, not on its final position (judged on the
/// final position, the first order would report "never arrived"), and each carries the spec's
/// stimulus number. The run's JUnit XML holds one test case per expectation.
#[test]
fn two_orders_moving_one_servo_are_each_judged_on_their_own() {
    let scenario = spec("servo-move-twice");
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("out");
    let report = run(&scenario, &out, |_| {});
    assert!(report.passed, "{}", explain(&report));
    let arrivals: Vec<(usize, u8, u16, f64)> = report
        .arrivals
        .iter()
        .flat_map(|o| o.servos.iter().map(move |a| (o.stimulus, a)))
        .map(|(stimulus, a)| {
            let after = a
                .after_ns
                .unwrap_or_else(|| panic!("stimulus {stimulus}: servo {} never arrived", a.id));
            (stimulus, a.id, a.destination, run_format::clock::ms(after))
        })
        .collect();
    assert_eq!(arrivals.len(), 2, "{arrivals:?}");
    for (k, (stimulus, id, dest, after)) in arrivals.iter().enumerate() {
        assert_eq!((*stimulus, *id), (k, 10));
        assert_eq!(*dest, [12000, 18000][k]);
        assert!((475.0..=525.0).contains(after), "stimulus {k}: {after} ms");
    }
    let summary = rig_scenario::report::summary(&report);
    assert!(
        summary.contains("stimulus 0: servo 10 -> 12000 arrived after")
            && summary.contains("stimulus 1: servo 10 -> 18000 arrived after"),
        "{summary}"
    );

    let junit = std::fs::read_to_string(last_junit().expect("a JUnit file")).unwrap();
    assert_eq!(
        junit.matches("<testcase ").count(),
        report.assertions.len(),
        "{junit}"
    );
    assert!(
        junit.contains("name=\"servo 10 reaches 12000 in 500 ms ± 5 %\""),
        "{junit}"
    );
    assert!(!junit.contains("<failure"), "{junit}");
}
