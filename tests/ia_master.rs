//! `specs/ia-master.toml`: the IA image itself is the bus master in QEMU. Its firmware runs
//! board-logic's bus master (the one the emulated IA wraps) on its bus UART: it scans the
//! address range, finds the two MF images and polls them every cycle. The rig only watches
//! the wire: every poll to a board is answered within the 500 µs latency budget, measured
//! on the wire; no bus error; both boards answer to the end of the run; the IA's own log
//! says it found both and never lost one; a second run writes the same byte trace.
use hil_suites::{run, spec};

#[test]
fn the_ia_image_discovers_and_polls_two_mf_images_within_the_answer_window() {
    let scenario = spec("ia-master");
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("out");
    let report = run(&scenario, &out, |_| {});
    let summary = rig_scenario::report::summary(&report);
    assert!(report.passed, "{summary}");
    assert!(report.bus.absent.is_empty(), "{summary}");
    assert_eq!(report.bus.timeouts, 0, "{summary}");
    // The IA polled on its own: ~10 ms cycles after ~100 ms of discovery over 16 addresses.
    for node in ["mf1", "mf3"] {
        let l = &report.latency[node];
        assert_eq!(l.clock, run_format::Clock::Virtual);
        assert!(l.count >= 80, "{node}: only {} answers\n{summary}", l.count);
        assert!(l.max_ns < 500_000, "{node}: {} ns\n{summary}", l.max_ns);
    }
    // Every question the IA put to a board was answered, and paired on the wire.
    let frames = std::fs::read_to_string(out.join("frames.jsonl")).unwrap();
    let rows: Vec<serde_json::Value> = frames
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    let polls_to = |a: u64| {
        rows.iter()
            .filter(|r| r["node"] == "ia" && r["dst"] == a)
            .count()
    };
    let answered = |node: &str| {
        rows.iter()
            .filter(|r| r["node"] == node && r["latency_ns"].is_number())
            .count()
    };
    assert_eq!(
        polls_to(1),
        answered("mf1"),
        "a poll to mf1 went unanswered"
    );
    assert_eq!(
        polls_to(3),
        answered("mf3"),
        "a poll to mf3 went unanswered"
    );
    // The IA's own account (defmt log): both found, none lost, discovery over.
    let log = std::fs::read_to_string(out.join("logs/ia.log")).unwrap();
    for line in [
        "board found address=1",
        "board found address=3",
        "discovery done present=2",
    ] {
        assert!(log.contains(line), "no `{line}` in the IA's log:\n{log}");
    }
    assert!(!log.contains("board absent"), "{log}");
    assert!(!log.contains("timeout address="), "{log}");
    let own = log.matches("answer address=").count();
    assert!(own >= 2 * 80, "the IA logged only {own} answers");

    // Three QEMU boards, one of them the master, still repeat byte for byte.
    let again = tmp.path().join("again");
    let second = run(&scenario, &again, |_| {});
    assert!(second.passed, "{}", rig_scenario::report::summary(&second));
    let trace = |dir: &std::path::Path| std::fs::read(dir.join("trace.jsonl")).unwrap();
    assert!(
        trace(&out) == trace(&again),
        "trace.jsonl differs between two runs"
    );
}
