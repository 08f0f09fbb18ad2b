//! Whole matches: deterministic from the seed, the robot stays clear of the table's
//! obstacles, reaches the targets it is sent to, the files are written; bad output paths are
//! reported. Our robot alone: the motion board's Goto driven through the chassis, and a push
//! into the border reported blocked.
use board_logic::mf::pose_report;
use bus_protocol::MotionState as WireState;
use match_sim::{run, MatchResult, OurRobot, SimConfig, ROBOT_RADIUS};
use motion::{BlockReason, MotionState};
use pathfinding::{table2015, Point};
use std::process::Command;
use strategy::Colour;

fn play(seed: u64, colour: Colour, opponent: bool, dir: &std::path::Path) -> MatchResult {
    run(&SimConfig {
        seed,
        colour,
        opponent,
        out_dir: dir.to_path_buf(),
    })
    .unwrap()
}

#[test]
fn same_seed_same_files() {
    let (a, b) = (tempfile::tempdir().unwrap(), tempfile::tempdir().unwrap());
    let mut ra = play(7, Colour::Yellow, true, a.path());
    let mut rb = play(7, Colour::Yellow, true, b.path());
    for f in ["actions.log", "match.svg"] {
        let fa = std::fs::read(a.path().join(f)).unwrap();
        let fb = std::fs::read(b.path().join(f)).unwrap();
        assert!(!fa.is_empty());
        assert!(fa == fb, "{f} differs between two runs of seed 7");
    }
    // Everything but where the files went.
    ra.files.clear();
    rb.files.clear();
    assert!(ra == rb, "the results of two runs of seed 7 differ");
    // Another seed, another opponent script.
    let c = tempfile::tempdir().unwrap();
    let rc = play(8, Colour::Yellow, true, c.path());
    assert_ne!(ra.opponent_track, rc.opponent_track);
    assert_ne!(
        std::fs::read(a.path().join("actions.log")).unwrap(),
        std::fs::read(c.path().join("actions.log")).unwrap()
    );
}

/// Every arrival the motion board reports is on the `Goto` target sent last: the pose it
/// reports within a mm (its odometry arrives within 0.5 mm; the wire rounds to the mm), the
/// chassis within a few mm of it. And a match has at least 20 of them.
fn assert_arrivals_on_target(seed: u64, r: &MatchResult) {
    assert!(
        r.arrivals.len() >= 20,
        "seed {seed}: {} arrivals\n{}",
        r.arrivals.len(),
        r.log
    );
    for a in &r.arrivals {
        assert!(
            a.told.dist(a.target) <= 1,
            "seed {seed}: reported arrival {a:?} off its target\n{}",
            r.log
        );
        assert!(
            a.truth.dist(a.target) <= 5,
            "seed {seed}: the chassis {a:?} is off the target\n{}",
            r.log
        );
    }
}

/// Without an opponent nothing goes wrong but the clock: the firmware's controller (500 mm/s,
/// turning at 3 rad/s with its accelerations) leaves the last action, the far clapperboard,
/// unfinished at 90 s.
#[test]
fn without_opponent_only_the_match_end_interrupts() {
    let d = tempfile::tempdir().unwrap();
    let r = play(1, Colour::Yellow, false, d.path());
    assert_eq!(r.score, 49, "{}", r.log);
    assert_eq!(r.done.len(), 8, "{}", r.log);
    assert_eq!(r.interruptions, 1, "{}", r.log);
    assert!(
        r.log.lines().any(
            |l| l.starts_with("90.000 s interrupted clapperboard_2380 at step")
                && l.contains(": MatchEnd")
        ),
        "{}",
        r.log
    );
    // The one Stop is the match end's: the last action was driving.
    assert_eq!(r.stops, 1, "{}", r.log);
    assert_eq!(r.blocked, 0);
    assert_arrivals_on_target(1, &r);
    assert!(r.opponent_track.is_empty());
    insta::assert_snapshot!("no_opponent_summary", r.log.lines().last().unwrap());
}

/// Our robot's centre, as reported and in truth, never enters a static obstacle inflated by
/// its radius (a few mm of tolerance for the pose's rounding), whatever the opponent does; it
/// is never blocked, reaches its targets, and scores. The pose the brain is given is the
/// board's last report: at most 100 ms old, so within 60 mm of the chassis at 500 mm/s (in
/// practice fresh: the board's 100 ms cadence starts at each order, and orders go at ticks).
#[test]
fn the_robot_stays_clear_of_the_table_and_scores() {
    for (seed, colour) in [
        (1, Colour::Yellow),
        (2, Colour::Green),
        (3, Colour::Yellow),
        (4, Colour::Green),
    ] {
        let d = tempfile::tempdir().unwrap();
        let r = play(seed, colour, true, d.path());
        assert!(r.score >= 20, "seed {seed}: {}", r.log);
        assert_eq!(r.track.len(), 901, "one pose per 100 ms tick, 0..=90 s");
        assert_eq!(r.truth_track.len(), 901);
        assert_eq!(r.blocked, 0, "seed {seed}: {}", r.log);
        assert_arrivals_on_target(seed, &r);
        let mut lag = 0;
        for (told, truth) in r.track.iter().zip(&r.truth_track) {
            lag = lag.max(told.dist(*truth));
        }
        assert!(
            lag <= 60,
            "seed {seed}: reported pose {lag} mm from the chassis"
        );
        for (which, track) in [("reported", &r.track), ("chassis", &r.truth_track)] {
            for (i, p) in track.iter().enumerate() {
                for o in table2015::OBSTACLES {
                    let inner = o.inflate(ROBOT_RADIUS - 3);
                    assert!(
                        !inner.contains(*p),
                        "seed {seed} tick {i}: {which} {p:?} inside {o:?}"
                    );
                }
                assert!(
                    (ROBOT_RADIUS - 3..=3000 - ROBOT_RADIUS + 3).contains(&p.x)
                        && (ROBOT_RADIUS - 3..=2000 - ROBOT_RADIUS + 3).contains(&p.y),
                    "seed {seed} tick {i}: {which} {p:?} too close to the border"
                );
            }
        }
        assert!(r.log.contains("match end"));
        let svg = std::fs::read_to_string(d.path().join("match.svg")).unwrap();
        assert!(svg.starts_with("<svg") && svg.trim_end().ends_with("</svg>"));
        assert!(
            svg.contains("stroke=\"#ff4500\""),
            "the opponent's track is drawn"
        );
    }
}

#[test]
fn green_starts_on_the_green_side() {
    let d = tempfile::tempdir().unwrap();
    let r = play(1, Colour::Green, false, d.path());
    assert_eq!(r.track[0], Point::new(2800, 1000));
    assert_eq!(r.truth_track[0], Point::new(2800, 1000));
    assert_eq!(r.score, 49, "{}", r.log);
    assert_arrivals_on_target(1, &r);
}

#[test]
fn cli_writes_the_files_and_reports_bad_output_paths() {
    let d = tempfile::tempdir().unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_match-sim"))
        .args(["--seed", "5", "--colour", "green", "--out"])
        .arg(d.path().join("run"))
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(stdout.starts_with("score "), "{stdout}");
    assert!(d.path().join("run/actions.log").is_file());
    assert!(d.path().join("run/match.svg").is_file());
    // The output directory is a file.
    let file = d.path().join("file");
    std::fs::write(&file, "x").unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_match-sim"))
        .arg("--out")
        .arg(&file)
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(1));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.starts_with("match-sim: cannot write"), "{err}");
    // A bad colour is refused by the parser.
    let out = Command::new(env!("CARGO_BIN_EXE_match-sim"))
        .args(["--colour", "blue", "--out"])
        .arg(d.path())
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
}

/// Runs `robot` until the board reports `state` (polled by the IA) or `limit_us` passes;
/// returns when it was reported.
fn run_until_told(robot: &mut OurRobot, state: WireState, limit_us: u64) -> Option<u64> {
    while robot.now_us() < limit_us {
        robot.run_until(robot.now_us() + 10_000);
        if robot.told_state() == state {
            return Some(robot.now_us());
        }
    }
    None
}

/// A Goto is the firmware's: the chassis drives there through its motors (turning toward the
/// target first, as `motion`'s controller does), in about the trapezoid's time at
/// `motion::Config::DEFAULT` (0.5 m/s, 1 m/s²: 2.5 s for 1000 mm, plus part of the turn); the IA is
/// told it arrived, with the board's odometry pose; the chassis's ground truth agrees.
#[test]
fn a_goto_drives_the_chassis_through_the_board() {
    let mut robot = OurRobot::new(Point::new(200, 1000), 0.0).unwrap();
    assert_eq!(robot.told_point(), Point::new(200, 1000));
    robot
        .order(&strategy::Order::Goto(Point::new(1000, 1600)))
        .unwrap();
    // 0.2 s in: turning in place toward the target's bearing (0.64 rad).
    robot.run_until(200_000);
    let p = robot.chassis().pose();
    assert!(p.theta_rad > 0.05 && p.theta_rad < 0.4, "{p:?}");
    assert!((p.x_mm - 200.0).hypot(p.y_mm - 1000.0) < 2.0, "{p:?}");
    // 1.05 s in: driving; the IA holds the pose of the last report (1.0 s, every 100 ms
    // since the order), not the odometry of now.
    robot.run_until(1_050_000);
    let now = pose_report(robot.board().motion().controller().pose());
    let told = robot.told_pose();
    let behind = f64::from(now.x_mm - told.x_mm).hypot(f64::from(now.y_mm - told.y_mm));
    assert!(
        (10.0..=30.0).contains(&behind),
        "told {told:?}, odometry {now:?}"
    );
    let arrived = run_until_told(&mut robot, WireState::Arrived, 6_000_000).unwrap_or_else(|| {
        panic!(
            "no arrival: {:?}",
            robot.board().motion().controller().telemetry()
        )
    });
    assert!(
        (2_500_000..=4_000_000).contains(&arrived),
        "arrived at {arrived} µs"
    );
    let ctrl = robot.board().motion().controller();
    assert_eq!(ctrl.state(), MotionState::Arrived);
    // What the IA holds is the odometry, as the wire carries it.
    assert_eq!(robot.told_pose(), pose_report(ctrl.pose()));
    assert_eq!(robot.told_point(), Point::new(1000, 1600));
    let truth = robot.chassis().pose();
    let off = (truth.x_mm - 1000.0).hypot(truth.y_mm - 1600.0);
    assert!(off < 5.0, "chassis {off:.1} mm from the target: {truth:?}");
    assert_eq!(robot.truth_point(), Point::new(1000, 1600));
}

/// A Goto into the border: the chassis is held by the wall with its footprint on it, the
/// board's controller declares itself blocked (stalled), and the IA is told so; a `Stop`
/// then brings it back to idle.
#[test]
fn a_goto_into_the_border_is_reported_blocked() {
    let mut robot = OurRobot::new(Point::new(2500, 1000), 0.0).unwrap();
    robot
        .order(&strategy::Order::Goto(Point::new(3000, 1000)))
        .unwrap();
    let blocked = run_until_told(&mut robot, WireState::Blocked, 5_000_000).unwrap_or_else(|| {
        panic!(
            "not blocked: {:?} at {:?}",
            robot.told_state(),
            robot.chassis().pose()
        )
    });
    let contact = robot.chassis().wall_contact().expect("against the wall");
    assert_eq!(contact.wall, emulators::chassis::Wall::East);
    assert!(
        blocked > contact.since_us && blocked - contact.since_us <= 250_000,
        "blocked reported {} µs after the contact",
        blocked - contact.since_us
    );
    let ctrl = robot.board().motion().controller();
    assert_eq!(ctrl.state(), MotionState::Blocked(BlockReason::Stalled));
    assert_eq!(robot.told_pose(), pose_report(ctrl.pose()));
    let truth = robot.chassis().pose();
    assert!((truth.x_mm - 2850.0).abs() < 2.0, "{truth:?}");
    assert!(
        (robot.told_point().x - 2850).abs() <= 2,
        "{:?}",
        robot.told_pose()
    );
    let changes = robot.take_changes();
    assert_eq!(
        changes.iter().map(|c| c.state).collect::<Vec<_>>(),
        [WireState::Moving, WireState::Blocked]
    );
    robot.order(&strategy::Order::Stop).unwrap();
    assert!(run_until_told(&mut robot, WireState::Idle, blocked + 2_000_000).is_some());
}
