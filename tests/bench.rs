//! The bench without hardware: the seed scenario with both MF boards in QEMU behind
//! pseudo-terminals, which the rig opens through its serial nodes exactly as it opens USB-RS485
//! adapters (`rig run SPEC --bench BENCH.toml` with `qemu = true`), on the host clock. It must
//! decode to the frames of the golden trace recorded over the Unix sockets in lockstep; the
//! latencies and how many poll cycles fit are the host's and are not compared.
use std::path::Path;

use hil_suites::{firmware_dir, frames_only, repo_root, snapshot_body, spec};
use rig_bench::bench_file::BenchFile;
use rig_bench::connect::connect;
use rig_scenario::run::host::HostBoards;
use rig_scenario::{Report, RunOptions, Scenario};

/// The seed scenario as the bench file `just bench-rehearsal` uses adapts it, and its boards
/// connected (booted in QEMU behind pseudo-terminals).
fn rehearsal() -> (Scenario, HostBoards) {
    let bench = BenchFile::load(&repo_root().join("specs/bench/rehearsal.toml")).unwrap();
    let scenario = bench.adapt(&spec("servo-move-seed"));
    let lpc = repo_root().join("firmware/target/lpc/thumbv7m-none-eabi/release");
    let boards = connect(
        &scenario,
        &bench,
        &firmware_dir(),
        &lpc,
        &mut rig_bench::connect::Quiet::default(),
    )
    .unwrap_or_else(|e| panic!("{e}"));
    (scenario, boards)
}

/// Runs `scenario` on the host clock around `boards`, into `out`.
fn run(scenario: &Scenario, boards: HostBoards, out: &Path) -> Report {
    rig_scenario::run::run_on_host(scenario, &RunOptions::new(out, firmware_dir()), boards)
        .unwrap_or_else(|e| panic!("{e}"))
}

#[test]
fn the_seed_scenario_through_pseudo_terminals_decodes_to_its_golden_frames() {
    let (scenario, boards) = rehearsal();
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path();
    let report = run(&scenario, boards, out);
    let summary = rig_scenario::report::summary(&report);
    assert_eq!(
        report.clock.clock,
        Some(run_format::Clock::Host),
        "{summary}"
    );
    assert_eq!(report.bus.decode_errors, 0, "{summary}");
    let frames = rig_scenario::replay::frames_of(out).unwrap();
    let unanswered: Vec<String> = rig_scenario::replay::exchanges(&frames)
        .iter()
        .filter(|x| x.answers.is_empty() && !x.question.contains("->0xff"))
        .map(|x| format!("{} at {:.3} ms", x.question, run_format::clock::ms(x.at_ns)))
        .collect();
    assert_eq!(
        report.bus.timeouts, 0,
        "unanswered: {unanswered:?}\n{summary}"
    );
    assert!(report.bus.absent.is_empty(), "{summary}");
    let got = std::fs::read_to_string(out.join("golden.txt")).unwrap();
    let want = snapshot_body(&repo_root().join("specs/golden/servo-move-seed.snap"));
    let (got, want) = (frames_only(&got), frames_only(&want));
    if got != want {
        let at = got.iter().zip(&want).take_while(|(a, b)| a == b).count();
        let around = |v: &[String]| v[at.saturating_sub(3)..(at + 4).min(v.len())].join("\n  ");
        panic!(
            "the frames differ at line {at}:\nhere:\n  {}\nin the golden trace:\n  {}\n{summary}",
            around(&got),
            around(&want)
        );
    }
    // The boards' own logs are kept, as in a QEMU run.
    for (board, address) in [("mf1", 1), ("mf3", 3)] {
        let log = std::fs::read_to_string(out.join(format!("logs/{board}.log"))).unwrap();
        assert!(
            log.contains(&format!("boot board=MF address={address} ")),
            "{board}: {log}"
        );
        assert!(report.firmware_latency.contains_key(board), "{summary}");
        // Each rehearsed board's clock is measured against the host's, over the whole run.
        let c = report
            .clock
            .board_clocks
            .get(board)
            .unwrap_or_else(|| panic!("{summary}"));
        assert!(
            c.host_ns > 1_500_000_000 && c.board_ns > 1_000_000_000,
            "{board}: {c:?}"
        );
        assert!(
            summary.contains(&format!("{board}'s own clock against the host's")),
            "{summary}"
        );
    }
    // What the rehearsal can judge holds: the AX-12s arrive on time; the PWM servo's arrival
    // (timed by the emulated board's slow clock) is left out, and a warning says so.
    assert!(report.passed, "{summary}");
    assert!(
        report
            .warnings
            .iter()
            .any(|w| w.contains("servo 12's arrival time on mf1 is not judged in a rehearsal")),
        "{summary}"
    );
    assert!(
        report
            .assertions
            .iter()
            .any(|a| a.name == "servo 17 reaches 512 in 1000 ms ± 5 %" && a.passed),
        "{summary}"
    );
}

#[test]
fn frames_only_keeps_the_frames_and_drops_the_hosts_figures() {
    let lockstep = "ia 0x00->0x01 Poll budget=8\nmf1 0x01->0x00 NothingToSend  (+120 µs)\nia 0x00->0x01 Poll budget=8\nmf1 0x01->0x00 NothingToSend  (+20 µs)\n  (the 2 lines above: 30 times in all)\nia 0x00->0xff MatchEnd\n";
    let host = "ia 0x00->0x01 Poll budget=8\nmf1 0x01->0x00 NothingToSend  (+812 µs)\nia 0x00->0x01 Poll budget=8\nmf1 0x01->0x00 NothingToSend  (+790 µs)\nia 0x00->0x01 Poll budget=8\nmf1 0x01->0x00 NothingToSend  (+1020 µs)\nia 0x00->0xff MatchEnd\n";
    let want = [
        "ia 0x00->0x01 Poll budget=8",
        "mf1 0x01->0x00 NothingToSend",
        "ia 0x00->0xff MatchEnd",
    ];
    assert_eq!(frames_only(lockstep), want);
    assert_eq!(frames_only(host), want);
    // A missing answer is not a repeat.
    let lost = "ia 0x00->0x01 Poll budget=8\nmf1 0x01->0x00 NothingToSend\nia 0x00->0x01 Poll budget=8\nia 0x00->0xff MatchEnd\n";
    assert_ne!(frames_only(lost), want);
}

/// A bench board that goes away mid-run (here its QEMU is killed; on a bench, unplugged) is
/// reported with when it left; the run goes on with the other board and everything recorded
/// is written.
#[test]
fn a_board_that_goes_away_mid_run_is_reported_and_the_trace_is_kept() {
    let (scenario, boards) = rehearsal();
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path();
    let pid = boards.boards[1]
        .qemu
        .as_ref()
        .expect("a QEMU stand-in")
        .pid() as i32;
    let killer = std::thread::spawn(move || {
        std::thread::sleep(std::time::Duration::from_millis(600));
        // SAFETY: kill(2) on QEMU's pid, a child of this process.
        unsafe { libc::kill(pid, libc::SIGKILL) };
    });
    let report = run(&scenario, boards, out);
    killer.join().unwrap();
    let summary = rig_scenario::report::summary(&report);
    let faults: Vec<&String> = report.faults.keys().collect();
    assert_eq!(faults, ["mf3"], "{summary}");
    assert!(summary.contains("mf3: died at"), "{summary}");
    // mf1 kept answering after mf3 left, and the trace holds both boards' answers.
    let frames = rig_scenario::replay::frames_of(out).unwrap();
    let last = |node: &str| {
        frames
            .iter()
            .filter(|f| f.node == node)
            .map(|f| f.start_ns)
            .max()
            .unwrap_or(0)
    };
    let (mf1, mf3) = (last("mf1"), last("mf3"));
    assert!(mf3 > 0, "mf3 answered until it left");
    assert!(
        mf1.saturating_sub(mf3) > 1_000_000_000,
        "mf1 answered to the end: {mf1} ns vs {mf3} ns"
    );
}
