//! The whole robot plays a match (issue 20): the IA board's brain (lifecycle, strategy, A*),
//! the MF boards driving the chassis and the power board, judged by the rig's referee from the
//! ground truth and the pins (`specs/match-native.toml`, `specs/match-estop-native.toml`).
use hil_suites::{explain, read_run, run, spec};
use run_format::game::Match;

fn the_match(report: &rig_scenario::Report) -> &Match {
    report
        .r#match
        .as_ref()
        .unwrap_or_else(|| panic!("no match figures: {}", explain(report)))
}

/// A whole 90 s match on native boards: it starts at the jack's pull, the robot leaves its
/// zone, plays actions the referee scores (the clapperboards its arms sweep: the regression of
/// the table's PWM units, given in µs where the protocol wants 0.1 µs, which the MF boards
/// refused), stops before 90 s and nothing moves after; the IA's own score is reported beside
/// the referee's, and where they differ the report says so.
#[test]
fn a_native_match_is_played_and_the_referee_scores_it() {
    let scenario = spec("match-native");
    let tmp = tempfile::tempdir().unwrap();
    let report = run(&scenario, tmp.path(), |_| {});
    assert!(report.passed, "{}", explain(&report));
    let m = the_match(&report);
    assert_eq!(m.jack_pulled_ns, Some(1_000_000_000));
    let started = m.started_ns.expect("started");
    assert!(started - 1_000_000_000 < 1_000_000, "{started}");
    let ended = m.ended_ns.expect("ended") - 1_000_000_000;
    assert!((89_500_000_000..89_600_000_000).contains(&ended), "{ended}");
    assert!(!m.ended_on_fault);
    assert_eq!(m.end_reason.as_deref(), Some("time"));
    assert!(m.moved_after_end_mm.is_some_and(|d| d < 2.0), "{m:?}");
    assert!(m.stopped_at_ns.is_some_and(|t| t < 91_000_000_000));
    for c in ["clapperboard-320", "clapperboard-920"] {
        let e = m.elements.iter().find(|e| e.name == c);
        assert!(
            e.is_some_and(|e| e.closed && e.points == 5),
            "{c} not closed: {:?}",
            m.elements
        );
    }
    assert!(m.score >= 20, "referee score {}", m.score);
    let ia = m.ia_score.expect("the IA logged its score");
    assert!(ia > 0);
    if ia != m.score {
        assert!(
            report.warnings.iter().any(|w| w.contains("disagree")),
            "{:?}",
            report.warnings
        );
    }
    let done = m.actions.iter().filter(|a| a.event == "done").count();
    assert!(done >= 3, "{:?}", m.actions);
    assert!(m.contacts.is_empty(), "{:?}", m.contacts);
    assert!(!m.opponents[0].points.is_empty() && !m.robot.is_empty());
    // The IA's log, as the image's defmt lines read, is in the run directory.
    let log = read_run(tmp.path(), "logs/ia.log");
    assert!(log.contains("match started late_us=0"), "{log}");
}

/// The e-stop 19 s into the match: the MOSFET opens, the IA hears it at its next poll and ends
/// the match on a fault (its ended and fault LEDs), and the robot stands still.
#[test]
fn an_estop_mid_match_ends_it_on_a_fault() {
    let scenario = spec("match-estop-native");
    let tmp = tempfile::tempdir().unwrap();
    let report = run(&scenario, tmp.path(), |_| {});
    assert!(report.passed, "{}", explain(&report));
    let m = the_match(&report);
    assert!(m.ended_on_fault);
    assert_eq!(m.end_reason.as_deref(), Some("estop"));
    let ended = m.ended_ns.expect("ended");
    assert!(
        (20_000_000_000..20_020_000_000).contains(&ended),
        "ended {ended} ns, the e-stop at 20 s"
    );
    assert!(m.moved_after_end_mm.is_some_and(|d| d < 2.0));
}

/// A jack pulled before the boards are discovered: the match starts only once they are, and
/// the report says how late (the IA's log and the LEDs against the jack).
#[test]
fn a_jack_pulled_too_early_starts_the_match_late_and_says_so() {
    let mut scenario = spec("match-native");
    scenario.duration_ms = 2_000;
    if let Some(m) = scenario.r#match.as_mut() {
        m.jack_pulled_ms = Some(5);
    }
    scenario.expectations.clear();
    let tmp = tempfile::tempdir().unwrap();
    let report = run(&scenario, tmp.path(), |_| {});
    let m = the_match(&report);
    let late = m.started_ns.expect("started") - m.jack_pulled_ns.expect("pulled");
    assert!(late > 1_000_000, "started {late} ns after the jack");
    let said = m
        .actions
        .iter()
        .find(|a| a.event == "started")
        .expect("a started line");
    let late_us: u64 = said
        .detail
        .strip_prefix("late_us=")
        .and_then(|v| v.parse().ok())
        .expect("late_us");
    assert!(
        late_us * 1000 <= late && late - late_us * 1000 < 1_000_000,
        "{late_us} µs vs {late} ns"
    );
}

/// The actions the IA logged, as (event, action, detail), until `until_ns`.
fn actions(m: &Match, until_ns: u64) -> Vec<(String, Option<String>, String)> {
    m.actions
        .iter()
        .filter(|a| a.t_ns <= until_ns && a.action.is_some())
        .map(|a| (a.event.clone(), a.action.clone(), a.detail.clone()))
        .collect()
}

/// The match's first 6 s with the IA, MF 1 and power images in QEMU (`specs/match-qemu.toml`
/// shortened: a full match is `just bench-match`): the IA image starts at the jack's pull,
/// plans and drives as the native IA board does (the same actions, the same A* costs: one
/// code), the robot leaves its zone, and the image's strategy ticks stay within the issue's
/// budget in guest time (2 ms worst, 5 % of the CPU). The end is not judged, and the report
/// says so.
#[test]
fn the_ia_image_plays_the_match_as_the_native_board_does() {
    let mut scenario = spec("match-qemu");
    scenario.duration_ms = 6_000;
    let tmp = tempfile::tempdir().unwrap();
    let report = run(&scenario, &tmp.path().join("qemu"), |_| {});
    assert!(report.passed, "{}", explain(&report));
    assert!(
        report.warnings.iter().any(|w| w.contains("is not judged")),
        "{:?}",
        report.warnings
    );
    let m = the_match(&report);
    let started = m.started_ns.expect("started") - 1_000_000_000;
    assert!(started < 5_000_000, "{started} ns after the jack");
    let left = m.left_start_zone_ns.expect("left its zone") - 1_000_000_000;
    assert!(left < 2_000_000_000, "{left}");
    let cpu = m.ia_cpu.expect("the image's cpu lines");
    assert!(cpu.ticks >= 40, "{cpu:?}");
    assert!(cpu.worst_tick_ns <= 2_000_000, "{cpu:?}");
    assert!(cpu.busiest_share_pct <= 5.0, "{cpu:?}");

    let mut native = spec("match-native");
    native.duration_ms = 6_000;
    let n = run(&native, &tmp.path().join("native"), |_| {});
    let nm = the_match(&n);
    let (q, nat) = (actions(m, 6_000_000_000), actions(nm, 6_000_000_000));
    assert!(q.len() >= 3, "{q:?}");
    assert_eq!(q, nat, "the image and the native board chose differently");
}

/// The homologation on native boards (`specs/homologation-native.toml`): a wooden robot put on
/// the segment the robot is about to drive along the clapperboards, taken off 2 s later, and an
/// opponent parked on a cup's approach all match. The robot never touches either; it goes round
/// the wooden robot (a waypoint off the wall's line while it stands), keeps that segment when it
/// vanishes and re-plans at the waypoint (no new target until then); the arm, going round,
/// misses a clapperboard the IA believes closed, and the referee says so; the blocked cup is
/// never done, and the match is not blocked by it.
#[test]
fn the_homologation_goes_round_the_wooden_robot_and_plays_around_the_parked_one() {
    let scenario = spec("homologation-native");
    let tmp = tempfile::tempdir().unwrap();
    let report = run(&scenario, tmp.path(), |_| {});
    assert!(report.passed, "{}", explain(&report));
    let m = the_match(&report);
    assert!(m.contacts.is_empty(), "{:?}", m.contacts);
    // Going round: a target off the wall's line (y = 200) while the wooden robot stands.
    let (put, gone) = (8_500_000_000u64, 10_500_000_000u64);
    let round: Vec<_> = m
        .targets
        .iter()
        .filter(|t| (put..gone).contains(&t.t_ns))
        .collect();
    assert!(round.iter().any(|t| t.y_mm > 400.0), "{:?}", m.targets);
    // Kept its segment when it vanished: the next target is the waypoint's, not at once.
    let next = m
        .targets
        .iter()
        .find(|t| t.t_ns >= gone)
        .expect("a target after");
    assert!(
        next.t_ns > gone + 500_000_000,
        "re-planned at once: {next:?}"
    );
    let claimed = m
        .actions
        .iter()
        .any(|a| a.event == "done" && a.action.as_deref() == Some("clapperboards_320_920"));
    let c320 = m.elements.iter().find(|e| e.name == "clapperboard-320");
    assert!(claimed, "{:?}", m.actions);
    assert!(c320.is_none_or(|e| !e.closed), "{c320:?}");
    assert!(m.ia_score.is_some_and(|s| s > m.score));
    assert!(
        !m.actions
            .iter()
            .any(|a| a.event == "done" && a.action.as_deref() == Some("cup_1500_350")),
        "the cup behind the parked opponent was done"
    );
    assert!(m.moved_after_end_mm.is_some_and(|d| d < 2.0));
}
