//! The power board (issue 20 item 2): its image in QEMU on the bus, the battery and the e-stop
//! played over its I/O link, its MOSFET feeding the chassis's motors (`specs/power-estop.toml`),
//! and the same board native (`specs/power-estop-native.toml`). The rig judges from the pins
//! and the wire.
use std::path::Path;

use hil_suites::{assert_golden, explain, frames_only, read_run, run, spec};
use rig_scenario::Report;

/// The measured value of the assertion whose name contains `what` (times: whole ns).
fn measured(report: &Report, what: &str) -> f64 {
    let a = report
        .assertions
        .iter()
        .find(|a| a.name.contains(what))
        .unwrap_or_else(|| panic!("no assertion about {what:?}: {}", explain(report)));
    a.measured
        .as_f64()
        .unwrap_or_else(|| panic!("{what}: {a:?}"))
}

/// The frames of `frames.jsonl` whose text starts with `what`, with their start (ms).
fn frames(out: &Path, what: &str) -> Vec<(f64, String)> {
    read_run(out, "frames.jsonl")
        .lines()
        .map(|l| serde_json::from_str::<run_format::Frame>(l).expect("a frame"))
        .filter(|f| f.text.contains(what))
        .map(|f| (f.start_ns as f64 / 1e6, f.text))
        .collect()
}

/// The QEMU power image: the e-stop opens the MOSFET within 1 ms of the button (pin to pin),
/// the IA hears of it at its next poll, the wheels stop, a `SetPower` while pressed is
/// refused `Busy` and one after the release accepted; the conversation is the golden trace
/// `specs/golden/power-estop.snap` (`just bless`) and repeats byte for byte.
#[test]
fn the_estop_cuts_the_motors_the_ia_hears_it_and_the_stop_latches() {
    let scenario = spec("power-estop");
    let tmp = tempfile::tempdir().unwrap();
    let (a, b) = (tmp.path().join("a"), tmp.path().join("b"));
    let report = run(&scenario, &a, |_| {});
    assert!(report.passed, "{}", explain(&report));
    let mosfet_ns = measured(&report, "the MOSFET opens");
    assert!(mosfet_ns > 0.0 && mosfet_ns < 1e6, "{mosfet_ns} ns");
    let stopped_ns = measured(&report, "the wheels stop");
    assert!(stopped_ns > 0.0, "the robot was moving: {stopped_ns} ns");
    let answers = frames(&a, "instruction=65");
    assert_eq!(answers.len(), 2, "{answers:?}");
    assert!(
        answers[0].1.starts_with("Nack") && answers[0].1.contains("Busy"),
        "{answers:?}"
    );
    assert!(answers[1].1.starts_with("Ack"), "{answers:?}");
    run(&scenario, &b, |_| {});
    assert!(
        read_run(&a, "trace.jsonl") == read_run(&b, "trace.jsonl"),
        "two runs wrote different traces"
    );
    assert_golden("power-estop", &a);
}

/// A golden trace's frames with each `voltage_mv=N` taken out, and the voltages in order.
fn without_voltages(golden: &str) -> (Vec<String>, Vec<i64>) {
    let mut volts = Vec::new();
    let frames = frames_only(golden)
        .into_iter()
        .map(|f| match f.split_once("voltage_mv=") {
            Some((head, tail)) => {
                let (v, rest) = tail.split_once(' ').unwrap_or((tail, ""));
                volts.push(v.parse().expect("a voltage"));
                format!("{head}voltage_mv=_ {rest}")
            }
            None => f,
        })
        .collect();
    (frames, volts)
}

/// The native power and MF boards hold the same expectations and say the same frames as the
/// QEMU images. What may differ: the answer latencies (declared, not instruction-counted) and,
/// by an ADC count or two, the voltages (the battery is sampled every 10 ms under a motor
/// current that follows the MF's duties, whose timing differs by microseconds).
#[test]
fn the_native_power_board_talks_as_its_image() {
    let tmp = tempfile::tempdir().unwrap();
    let (q, n) = (tmp.path().join("qemu"), tmp.path().join("native"));
    let qemu = run(&spec("power-estop"), &q, |_| {});
    let native = run(&spec("power-estop-native"), &n, |_| {});
    assert!(qemu.passed, "{}", explain(&qemu));
    assert!(native.passed, "{}", explain(&native));
    let (nf, nv) = without_voltages(&read_run(&n, "golden.txt"));
    let (qf, qv) = without_voltages(&read_run(&q, "golden.txt"));
    assert_eq!(
        nf, qf,
        "the native boards' conversation differs from the images'"
    );
    for (a, b) in nv.iter().zip(&qv) {
        assert!(
            (a - b).abs() <= 13,
            "native {a} mV, QEMU {b} mV: {nv:?} / {qv:?}"
        );
    }
}

/// A board whose divider is not the one its firmware assumes (here the plant's bottom resistor
/// is 12 kΩ, the firmware's 15 kΩ): the voltage it reports is wrong, and the battery
/// expectation fails naming the difference. Native boards: the same logic, quicker.
#[test]
fn a_wrong_divider_fails_the_battery_expectation() {
    let mut scenario = spec("power-estop-native");
    scenario.power.as_mut().expect("[power]").divider_bottom_ohm = 12_000;
    let tmp = tempfile::tempdir().unwrap();
    let report = run(&scenario, tmp.path(), |_| {});
    assert!(!report.passed);
    let off = measured(&report, "reports the pack's voltage");
    // 12/112 of 16.8 V on the pin, read as 15/115: 16.8 × (12/112) × (115/15) = 13.8 V.
    assert!((off - 3_000.0).abs() < 100.0, "{off} mV off");
}
