//! Whole matches: deterministic from the seed, the robot stays clear of the table's
//! obstacles, the files are written; bad output paths are reported.
use match_sim::{run, MatchResult, SimConfig, ROBOT_RADIUS};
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

#[test]
fn without_opponent_every_action_is_done() {
    let d = tempfile::tempdir().unwrap();
    let r = play(1, Colour::Yellow, false, d.path());
    assert_eq!(r.score, 54, "{}", r.log);
    assert_eq!(r.interruptions, 0);
    assert_eq!(r.stops, 0);
    assert!(r.opponent_track.is_empty());
    insta::assert_snapshot!("no_opponent_summary", r.log.lines().last().unwrap());
}

/// Our robot's centre never enters a static obstacle inflated by its radius (a few mm of
/// tolerance for the pose's rounding), whatever the opponent does; and it scores.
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
        for (i, p) in r.track.iter().enumerate() {
            for o in table2015::OBSTACLES {
                let inner = o.inflate(ROBOT_RADIUS - 3);
                assert!(
                    !inner.contains(*p),
                    "seed {seed} tick {i}: {p:?} inside {o:?}"
                );
            }
            assert!(
                (ROBOT_RADIUS - 3..=3000 - ROBOT_RADIUS + 3).contains(&p.x)
                    && (ROBOT_RADIUS - 3..=2000 - ROBOT_RADIUS + 3).contains(&p.y),
                "seed {seed} tick {i}: {p:?} too close to the border"
            );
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
    assert_eq!(r.score, 54);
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
