//! Motion end to end (issue 9): one MF board runs the real firmware in QEMU, its encoder
//! counts and motor duties cross the I/O link to the rig's chassis model on the run's virtual
//! clock, the emulated IA sends the orders. Each test fails if the robot does not arrive,
//! turn in place, get refused or get blocked as its scenario says, whatever `report.passed`
//! says, and checks the run directory's trajectory files.
use std::path::Path;

use hil_suites::{run, spec};
use rig_scenario::Report;

fn explain(report: &Report) -> String {
    rig_scenario::report::summary(report)
}

/// The legs of the run: each arrived, odometry within 1 mm of its target, within 10 % of
/// the trapezoid's time.
fn assert_every_leg_arrives(report: &Report, legs: usize) {
    let m = report
        .motion
        .as_ref()
        .expect("a motion run reports its legs");
    assert_eq!(m.legs.len(), legs, "{}", explain(report));
    for leg in &m.legs {
        let t = leg.time_ms.unwrap_or_else(|| {
            panic!(
                "stimulus {} never arrived at {}\n{}",
                leg.stimulus,
                leg.target,
                explain(report)
            )
        });
        assert!(
            (t / leg.theoretical_ms - 1.0).abs() <= 0.10,
            "stimulus {}: {t} ms against {} ms",
            leg.stimulus,
            leg.theoretical_ms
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
    let report = run(&spec("goto-square"), tmp.path(), |_| {});
    assert!(report.passed, "{}", explain(&report));
    assert_every_leg_arrives(&report, 4);
    assert_trajectory_files(tmp.path(), 4);
    let last = report
        .motion
        .as_ref()
        .unwrap()
        .states
        .last()
        .copied()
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
    let report = run(&spec("goto-uturn"), tmp.path(), |_| {});
    assert!(report.passed, "{}", explain(&report));
    assert_every_leg_arrives(&report, 1);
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
        m.wall_contact_ms.expect("the chassis reached the wall"),
        m.blocked_reported_ms.expect("the board reported blocked"),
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
        m.encoder_stuck_ms.expect("the encoder got stuck"),
        m.blocked_reported_ms.expect("the board reported blocked"),
    );
    assert!(
        blocked - stuck <= 200.0,
        "blocked {blocked} ms, stuck {stuck} ms"
    );
    assert_eq!(m.wall_contact_ms, None, "it stopped before any wall");
}

#[test]
fn legs_are_judged_against_the_limits_the_ia_set() {
    let tmp = tempfile::tempdir().unwrap();
    let report = run(&spec("goto-slow"), tmp.path(), |_| {});
    assert!(report.passed, "{}", explain(&report));
    assert_every_leg_arrives(&report, 2);
    // A trapezoid long enough to cruise: distance / speed + speed / acceleration. The spec
    // sets 250 mm/s and 1 rad/s; the accelerations stay the firmware's 1000 mm/s² and 10 rad/s².
    let trapezoid_ms = |d: f64, v: f64, a: f64| (d / v + v / a) * 1e3;
    let legs = &report.motion.as_ref().unwrap().legs;
    let want = [
        trapezoid_ms(1000.0, 250.0, 1000.0),
        trapezoid_ms(1.571, 1.0, 10.0),
    ];
    for (leg, want) in legs.iter().zip(want) {
        assert!(
            (leg.theoretical_ms - want).abs() < 1.0,
            "stimulus {}: {} ms, the limits in force give {want} ms",
            leg.stimulus,
            leg.theoretical_ms
        );
    }
}
