//! Native boards (`kind = "native"`): the MF firmware's own state machine on the rig's virtual
//! clock, no QEMU. `specs/servo-move-native.toml` is the seed scenario with both MF boards
//! native: it must hold the seed's expectations, have the seed's conversation on the bus, repeat
//! byte for byte, show on the wire the answer delay it declares, and share a bus with a QEMU
//! board.

use hil_suites::{
    assert_golden, explain, frames_only, read_run, repo_root, run, snapshot_body, spec,
};
use rig_scenario::spec::NodeSpec;
use rig_scenario::Report;

/// The seed scenario on two native MF boards: its expectations hold, its frames are the QEMU
/// seed's (`specs/golden/servo-move-seed.snap`, without the latencies and repeat counts),
/// every answer is on the wire exactly its declared 20 µs after its question, and a second
/// run writes the same trace byte for byte. Its own golden trace is
/// `specs/golden/servo-move-native.snap` (`just bless`).
#[test]
fn the_seed_on_native_boards_holds_talks_as_the_qemu_seed_and_repeats() {
    let scenario = spec("servo-move-native");
    let tmp = tempfile::tempdir().unwrap();
    let (a, b) = (tmp.path().join("a"), tmp.path().join("b"));
    let report = run(&scenario, &a, |_| {});
    assert!(report.passed, "{}", explain(&report));
    for node in ["mf1", "mf3"] {
        let l = &report.latency[node];
        assert_eq!((l.min_ns, l.max_ns), (20_000, 20_000), "{node}: {l:?}");
        assert!(l.count > 150, "{node}: {l:?}");
    }
    assert!(
        report.firmware_latency.is_empty(),
        "a native board logs nothing about itself"
    );
    let seed = snapshot_body(&repo_root().join("specs/golden/servo-move-seed.snap"));
    assert_eq!(
        frames_only(&read_run(&a, "golden.txt")),
        frames_only(&seed),
        "the native boards' conversation differs from the QEMU images'"
    );
    run(&scenario, &b, |_| {});
    assert!(
        read_run(&a, "trace.jsonl") == read_run(&b, "trace.jsonl"),
        "two runs wrote different traces"
    );
    assert_golden("servo-move-native", &a);
}

/// One QEMU image and one native board on one bus: the run holds, the QEMU board answers in
/// its instruction-counted time, the native one in its declared time, and a declared delay
/// over the budget fails the latency expectation with the figure.
#[test]
fn a_qemu_board_and_a_native_board_share_one_bus() {
    let mut scenario = spec("servo-move-native");
    for node in &mut scenario.nodes {
        if node.name() == "mf1" {
            *node = NodeSpec::Qemu {
                name: "mf1".into(),
                firmware: "mf".into(),
                address: 1,
                jumpers: 0,
            };
        }
    }
    let tmp = tempfile::tempdir().unwrap();
    let report = run(&scenario, &tmp.path().join("mixed"), |_| {});
    assert!(report.passed, "{}", explain(&report));
    let (mf1, mf3) = (&report.latency["mf1"], &report.latency["mf3"]);
    assert_eq!((mf3.min_ns, mf3.max_ns), (20_000, 20_000), "{mf3:?}");
    assert_ne!(
        (mf1.min_ns, mf1.max_ns),
        (20_000, 20_000),
        "mf1 runs the image in QEMU: {mf1:?}"
    );
    assert!(
        report.firmware_latency.contains_key("mf1") && !report.firmware_latency.contains_key("mf3"),
        "{:?}",
        report.firmware_latency
    );

    for node in &mut scenario.nodes {
        if let NodeSpec::Native {
            answer_delay_us, ..
        } = node
        {
            *answer_delay_us = Some(600);
        }
    }
    let report = run(&scenario, &tmp.path().join("slow"), |_| {});
    assert!(!report.passed);
    assert_eq!(report.latency["mf3"].max_ns, 600_000);
    let budget = report
        .assertions
        .iter()
        .find(|a| a.name.starts_with("mf3: answer latency"))
        .expect("the latency expectation");
    assert!(
        !budget.passed && budget.measured == 600_000 && budget.unit == "ns",
        "{budget:?}"
    );
}

/// The Goto square on a native MF board, judged from the wire (a native board keeps no log):
/// every leg holds, and each leg's time is the QEMU image's to the millisecond (the same
/// control code on the same virtual clock and chassis; they differ by the answer timing, and
/// by the odometry's precision the judge reads: whole mm on the wire, full in the image's log).
#[test]
fn the_goto_square_on_a_native_board_drives_as_the_qemu_image() {
    let tmp = tempfile::tempdir().unwrap();
    let native = run(
        &spec("goto-square-native"),
        &tmp.path().join("native"),
        |_| {},
    );
    assert!(native.passed, "{}", explain(&native));
    let qemu = run(&spec("goto-square"), &tmp.path().join("qemu"), |_| {});
    assert!(qemu.passed, "{}", explain(&qemu));
    let times = |r: &Report| -> Vec<u64> {
        r.motion
            .as_ref()
            .expect("motion figures")
            .legs
            .iter()
            .map(|l| l.time_ns.expect("arrived"))
            .collect()
    };
    let (n, q) = (times(&native), times(&qemu));
    assert_eq!(n.len(), 4);
    for (k, (n, q)) in n.iter().zip(&q).enumerate() {
        assert!(
            n.abs_diff(*q) <= 1_000_000,
            "leg {k}: native {n} ns, QEMU {q} ns"
        );
    }
}

/// The IA's bus master as a native board (`board = "ia"`, the IA image's own
/// `Master::scanning_all`), polling two native MF boards: the QEMU `ia-master` scenario's
/// expectations hold, the MF boards answer exactly their declared 20 µs after each poll, the
/// master discovers both and probes the rest of the address range, its conversation is the
/// QEMU images' frame for frame, and a second run writes the same trace byte for byte.
#[test]
fn the_ia_master_runs_natively_and_repeats() {
    let scenario = spec("ia-master-native");
    let tmp = tempfile::tempdir().unwrap();
    let (a, b) = (tmp.path().join("a"), tmp.path().join("b"));
    let report = run(&scenario, &a, |_| {});
    assert!(report.passed, "{}", explain(&report));
    for node in ["mf1", "mf3"] {
        let l = &report.latency[node];
        assert_eq!((l.min_ns, l.max_ns), (20_000, 20_000), "{node}: {l:?}");
        assert!(l.count > 90, "{node}: {l:?}");
    }
    let golden = read_run(&a, "golden.txt");
    for probe in ["0x00->0x02 Poll", "0x00->0x10 Poll"] {
        assert!(golden.contains(probe), "no {probe}: the scan skipped it");
    }
    let qemu = tmp.path().join("qemu");
    let images = run(&spec("ia-master"), &qemu, |_| {});
    assert!(images.passed, "{}", explain(&images));
    assert_eq!(
        frames_only(&golden),
        frames_only(&read_run(&qemu, "golden.txt")),
        "the native master's conversation differs from the IA image's"
    );
    run(&scenario, &b, |_| {});
    assert!(
        read_run(&a, "trace.jsonl") == read_run(&b, "trace.jsonl"),
        "two runs wrote different traces"
    );
}
