//! Motion end to end (issue 9): one MF board runs the real firmware in QEMU, its encoder
//! counts and motor duties cross the I/O link to the rig's chassis model on the run's virtual
//! clock, the emulated IA sends the orders. Each test fails if the robot does not arrive,
//! turn in place, get refused or get blocked as its scenario says, whatever `report.passed`
//! says, and checks the run directory's trajectory files. Each leg's theoretical time comes
//! from the spec's `[chassis.limits]` (and the limits the IA sets), never from the firmware's
//! constants: a firmware that drives faster or slower than required fails here.
use std::path::Path;

use hil_suites::{explain, run, spec};
use rig_scenario::spec::Expectation;
use rig_scenario::{Report, Scenario};
use run_format::clock::ms;

/// The `time_pct` of the scenario's `motion` expectation.
fn time_pct(scenario: &Scenario) -> f64 {
    scenario
        .expectations
        .iter()
        .find_map(|e| match e {
            Expectation::Motion { time_pct, .. } => Some(*time_pct),
            _ => None,
        })
        .expect("a motion expectation")
}

/// A run from rest to rest at speed `v` and acceleration `a`: a trapezoid when it reaches `v`,
/// else a triangle (s). Written again here, from the spec's numbers, to check the judge's.
fn profile_s(d: f64, v: f64, a: f64) -> f64 {
    let d = d.abs();
    if d * a >= v * v {
        d / v + v / a
    } else {
        2.0 * (d / a).sqrt()
    }
}

/// The legs of the run: each arrived, odometry within 1 mm of its target, within the spec's
/// `time_pct` of the theoretical time. Prints each leg's figures (`--no-capture` shows them).
fn assert_every_leg_arrives(scenario: &Scenario, report: &Report, legs: usize) {
    let m = report
        .motion
        .as_ref()
        .expect("a motion run reports its legs");
    assert_eq!(m.legs.len(), legs, "{}", explain(report));
    let pct = time_pct(scenario);
    for leg in &m.legs {
        eprintln!(
            "{}: stimulus {} to {}: {:?} ms (board {:?} ms) against {:.1} ms",
            scenario.name,
            leg.stimulus,
            leg.target,
            leg.time_ns.map(ms),
            leg.board_time_ns.map(ms),
            ms(leg.theoretical_ns)
        );
    }
    for leg in &m.legs {
        let t = leg.time_ns.map(ms).unwrap_or_else(|| {
            panic!(
                "stimulus {} never arrived at {}\n{}",
                leg.stimulus,
                leg.target,
                explain(report)
            )
        });
        assert!(
            (t / ms(leg.theoretical_ns) - 1.0).abs() * 100.0 <= pct,
            "stimulus {}: {t} ms against {} ms (± {pct} %)\n{}",
            leg.stimulus,
            ms(leg.theoretical_ns),
            explain(report)
        );
        let e = leg.final_error.expect("odometry at arrival");
        assert!(
            e < 1.0,
            "stimulus {}: {e} mm from {}",
            leg.stimulus,
            leg.target
        );
    }
}

/// `trajectory.svg` holds the table, both trajectories and `targets` target circles;
/// `trajectory.csv` and `odometry.csv` are there.
fn assert_trajectory_files(out: &Path, targets: usize) {
    let svg = std::fs::read_to_string(out.join("trajectory.svg")).expect("trajectory.svg");
    assert!(svg.contains(r#"class="table""#));
    assert!(svg.contains(r#"data-label="ground truth""#));
    assert!(svg.contains(r#"data-label="odometry (board reports)""#));
    assert_eq!(svg.matches(r#"class="target""#).count(), targets);
    let truth = std::fs::read_to_string(out.join("trajectory.csv")).expect("trajectory.csv");
    assert!(truth.lines().count() > 100, "ground truth sampled");
    let odo = std::fs::read_to_string(out.join("odometry.csv")).expect("odometry.csv");
    assert!(odo.contains("pose-report") && odo.contains("log:arrived"));
}

#[test]
fn goto_square_arrives_at_every_corner_and_back() {
    let tmp = tempfile::tempdir().unwrap();
    let scenario = spec("goto-square");
    let report = run(&scenario, tmp.path(), |_| {});
    assert_every_leg_arrives(&scenario, &report, 4);
    assert!(report.passed, "{}", explain(&report));
    // The first leg is straight ahead, 1 m: its theoretical time is the spec's limits' profile
    // (2.5 s at the required 0.5 m/s and 1 m/s²), whatever the firmware drives at.
    let limits = scenario.chassis.as_ref().unwrap().limits();
    let want = profile_s(1000.0, limits.speed_mm_s, limits.accel_mm_s2) * 1e3;
    let first = &report.motion.as_ref().unwrap().legs[0];
    assert!(
        (ms(first.theoretical_ns) - want).abs() < 1e-6,
        "{} ms, the spec's limits give {want} ms",
        ms(first.theoretical_ns)
    );
    assert_trajectory_files(tmp.path(), 4);
    let last = report
        .motion
        .as_ref()
        .unwrap()
        .states
        .last()
        .cloned()
        .unwrap();
    assert_eq!(last.state, "arrived");
    assert!(
        (last.x_mm - 1000.0).hypot(last.y_mm - 700.0) < 1.0,
        "back at the start"
    );
}

#[test]
fn goto_uturn_turns_in_place_then_arrives() {
    let tmp = tempfile::tempdir().unwrap();
    let scenario = spec("goto-uturn");
    let report = run(&scenario, tmp.path(), |_| {});
    assert_every_leg_arrives(&scenario, &report, 1);
    assert!(report.passed, "{}", explain(&report));
    let turn = report
        .assertions
        .iter()
        .find(|a| a.name.contains("turns in place"))
        .expect("the turn-in-place expectation was judged");
    assert!(turn.measured.as_f64().is_some_and(|m| m < 5.0), "{turn:?}");
}

#[test]
fn goto_wall_is_refused_outside_the_table_and_blocked_at_the_border() {
    let tmp = tempfile::tempdir().unwrap();
    let report = run(&spec("goto-wall"), tmp.path(), |_| {});
    assert!(report.passed, "{}", explain(&report));
    let m = report.motion.as_ref().unwrap();
    let (contact, blocked) = (
        m.wall_contact_ns
            .map(ms)
            .expect("the chassis reached the wall"),
        m.blocked_reported_ns
            .map(ms)
            .expect("the board reported blocked"),
    );
    assert!(
        blocked >= contact && blocked - contact <= 200.0,
        "blocked {blocked} ms, contact {contact} ms"
    );
    assert!(m.states.iter().any(|s| s.state == "blocked"));
    assert!(report
        .assertions
        .iter()
        .any(|a| a.name.contains("refused") && a.passed));
}

#[test]
fn a_stuck_encoder_is_blocked_not_driven_forever() {
    let tmp = tempfile::tempdir().unwrap();
    let report = run(&spec("goto-stuck-encoder"), tmp.path(), |_| {});
    assert!(report.passed, "{}", explain(&report));
    let m = report.motion.as_ref().unwrap();
    let (stuck, blocked) = (
        m.encoder_stuck_ns.map(ms).expect("the encoder got stuck"),
        m.blocked_reported_ns
            .map(ms)
            .expect("the board reported blocked"),
    );
    assert!(
        blocked - stuck <= 200.0,
        "blocked {blocked} ms, stuck {stuck} ms"
    );
    assert_eq!(m.wall_contact_ns, None, "it stopped before any wall");
}

#[test]
fn legs_are_judged_against_the_limits_the_ia_set() {
    let tmp = tempfile::tempdir().unwrap();
    let scenario = spec("goto-slow");
    let report = run(&scenario, tmp.path(), |_| {});
    assert_every_leg_arrives(&scenario, &report, 2);
    assert!(report.passed, "{}", explain(&report));
    // The IA sets 250 mm/s and 1 rad/s (SetSpeedLimits); the accelerations stay the spec's
    // required ones ([chassis.limits]: 1000 mm/s², 10 rad/s²).
    let limits = scenario.chassis.as_ref().unwrap().limits();
    let legs = &report.motion.as_ref().unwrap().legs;
    let want = [
        profile_s(1000.0, 250.0, limits.accel_mm_s2) * 1e3,
        profile_s(1.571, 1.0, limits.rot_accel_mrad_s2 / 1000.0) * 1e3,
    ];
    for (leg, want) in legs.iter().zip(want) {
        assert!(
            (ms(leg.theoretical_ns) - want).abs() < 1.0,
            "stimulus {}: {} ms, the limits in force give {want} ms",
            leg.stimulus,
            ms(leg.theoretical_ns)
        );
    }
}
