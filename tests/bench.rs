//! The bench without hardware: the seed scenario with both MF boards in QEMU behind
//! pseudo-terminals, which the rig opens through its serial nodes exactly as it opens USB-RS485
//! adapters (`rig run SPEC --bench BENCH.toml` with `qemu = true`), on the host clock. It must
//! decode to the frames of the golden trace recorded over the Unix sockets in lockstep; the
//! latencies and how many poll cycles fit are the host's and are not compared.
use std::path::Path;

use hil_suites::{firmware_dir, repo_root, spec};
use rig_bench::bench_file::BenchFile;
use rig_bench::connect::connect;
use rig_scenario::RunOptions;

/// A golden trace without what the host clock changes: each answer's `(+N µs)` and the count
/// of a repeated block of lines.
fn frames_only(golden: &str) -> String {
    golden
        .lines()
        .map(|l| {
            let l = l.split("  (+").next().unwrap_or(l);
            match l.find(" times in all)") {
                Some(_) => l
                    .rsplit_once(": ")
                    .map_or(l.to_string(), |(head, _)| format!("{head}: repeated)")),
                None => l.to_string(),
            }
        })
        .collect::<Vec<_>>()
        .join("\n")
}

/// The body of an insta snapshot (after its front matter).
fn snapshot_body(path: &Path) -> String {
    let text = std::fs::read_to_string(path).expect("the golden trace");
    text.splitn(3, "---\n")
        .nth(2)
        .expect("front matter")
        .to_string()
}

#[test]
fn the_seed_scenario_through_pseudo_terminals_decodes_to_its_golden_frames() {
    // The bench file `just bench-rehearsal` uses.
    let bench = BenchFile::load(&repo_root().join("specs/bench/rehearsal.toml")).unwrap();
    let scenario = bench.adapt(&spec("servo-move-seed"));
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path();
    let boards = connect(&scenario, &bench, &firmware_dir()).unwrap_or_else(|e| panic!("{e}"));
    let report =
        rig_scenario::run::run_on_host(&scenario, &RunOptions::new(out, firmware_dir()), boards)
            .unwrap_or_else(|e| panic!("{e}"));
    let summary = rig_scenario::report::summary(&report);
    assert_eq!(report.clock.clock, "host", "{summary}");
    assert_eq!(report.bus.decode_errors, 0, "{summary}");
    assert_eq!(report.bus.timeouts, 0, "{summary}");
    assert!(report.bus.absent.is_empty(), "{summary}");
    let got = std::fs::read_to_string(out.join("golden.txt")).unwrap();
    let want = snapshot_body(&repo_root().join("specs/golden/servo-move-seed.snap"));
    assert_eq!(frames_only(&got), frames_only(&want), "{summary}");
    // The boards' own logs are kept, as in a QEMU run.
    for (board, address) in [("mf1", 1), ("mf3", 3)] {
        let log = std::fs::read_to_string(out.join(format!("logs/{board}.log"))).unwrap();
        assert!(
            log.contains(&format!("boot board=MF address={address} ")),
            "{board}: {log}"
        );
        assert!(report.firmware_latency.contains_key(board), "{summary}");
    }
}

#[test]
fn frames_only_keeps_the_frames_and_drops_the_hosts_figures() {
    let golden = "ia 0x00->0x01 Poll budget=8\nmf1 0x01->0x00 NothingToSend  (+20 µs)\n  (the 2 lines above: 30 times in all)\n";
    assert_eq!(
        frames_only(golden),
        "ia 0x00->0x01 Poll budget=8\nmf1 0x01->0x00 NothingToSend\n  (the 2 lines above: repeated)"
    );
}

/// A bench board that goes away mid-run (here its QEMU is killed; on a bench, unplugged) is
/// reported with when it left; the run goes on with the other board and everything recorded
/// is written.
#[test]
fn a_board_that_goes_away_mid_run_is_reported_and_the_trace_is_kept() {
    let bench = BenchFile::load(&repo_root().join("specs/bench/rehearsal.toml")).unwrap();
    let scenario = bench.adapt(&spec("servo-move-seed"));
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path();
    let boards = connect(&scenario, &bench, &firmware_dir()).unwrap_or_else(|e| panic!("{e}"));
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
    let report =
        rig_scenario::run::run_on_host(&scenario, &RunOptions::new(out, firmware_dir()), boards)
            .unwrap_or_else(|e| panic!("{e}"));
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
            .map(|f| f.start_us)
            .fold(0.0, f64::max)
    };
    let (mf1, mf3) = (last("mf1"), last("mf3"));
    assert!(mf3 > 0.0, "mf3 answered until it left");
    assert!(
        mf1 - mf3 > 1_000_000.0,
        "mf1 answered to the end: {mf1} µs vs {mf3} µs"
    );
}
