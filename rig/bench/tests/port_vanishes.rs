//! A bench board whose adapter goes away mid-run (here: the far end of its pty closes, as an
//! unplugged USB adapter's device does): the run goes on, the report names the board, the line
//! and when, and the trace holds everything until then.
mod support;

use std::io::{Read, Write};
use std::path::Path;
use std::time::{Duration, Instant};

use board_logic::mf::{MfBoard, MfConfig};
use bus_protocol::Address;
use rig_bench::serial::{self, SerialSettings};
use rig_bench::serial_node::SerialNode;
use rig_scenario::run::host::{HostBoard, HostBoards};
use rig_scenario::{Fate, RunOptions, Scenario};
use serialport::SerialPort;

#[test]
fn an_adapter_that_goes_away_is_reported_and_the_trace_is_kept() {
    let spec = Scenario::parse(
        "name = \"vanish\"\nduration_ms = 600\n[bus]\nbaud = 1_000_000\n[[node]]\nkind = \"emulated-ia\"\nname = \"ia\"\npoll = [1]\nanswer_timeout_ms = 20\n[[node]]\nkind = \"qemu\"\nname = \"mf1\"\nfirmware = \"mf\"\naddress = 1\n",
        Path::new("vanish.toml"),
    )
    .unwrap();
    let (mut far, path) = support::pty();
    let host = HostBoards::default();
    let opened = serial::open(&SerialSettings::new(&path, 1_000_000)).unwrap();
    let node = SerialNode::new("mf1", opened.port, false)
        .unwrap()
        .with_bus_frames()
        .with_reassembly(2_000_000);
    // The board: the MF state machine on the far end, for 300 ms; then the adapter is gone.
    let board = std::thread::spawn(move || {
        far.set_timeout(Duration::from_millis(1)).unwrap();
        let t0 = Instant::now();
        let mut mf = MfBoard::new(Address::new(1).unwrap(), MfConfig::DEFAULT);
        let mut buf = [0u8; 64];
        while t0.elapsed() < Duration::from_millis(300) {
            let n: usize = far.read(&mut buf).unwrap_or_default();
            for &b in &buf[..n] {
                if let Some(answer) = mf.on_bus_byte(b, t0.elapsed().as_micros() as u64).answer {
                    let _ = far.write_all(&answer);
                }
            }
        }
        drop(far);
    });
    let boards = HostBoards {
        bus: vec![Box::new(node)],
        boards: vec![HostBoard::hardware("mf1", 1)],
        ..host
    };
    let tmp = tempfile::tempdir().unwrap();
    let report =
        rig_scenario::run::run_on_host(&spec, &RunOptions::new(tmp.path(), tmp.path()), boards)
            .unwrap_or_else(|e| panic!("{e}"));
    board.join().unwrap();
    let summary = rig_scenario::report::summary(&report);
    match report.faults.get("mf1") {
        Some(Fate::Disconnected {
            line,
            reason,
            at_ns,
        }) => {
            assert_eq!(line, "bus", "{summary}");
            assert!(reason.contains("serial port"), "{reason}");
            assert!(*at_ns > 0, "{summary}");
        }
        other => panic!("mf1 should have left the bus: {other:?}\n{summary}"),
    }
    assert!(summary.contains("mf1: disconnected at"), "{summary}");
    // What was heard before is in the trace: polls and their answers.
    let frames = rig_scenario::replay::frames_of(tmp.path()).unwrap();
    assert!(
        frames
            .iter()
            .filter(|f| f.node == "mf1" && !f.error)
            .count()
            >= 5,
        "{summary}"
    );
    assert!(
        report.bus.timeouts > 0,
        "the polls after it left went unanswered: {summary}"
    );
}
