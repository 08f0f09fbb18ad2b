//! A flashed board's RTT log read by its own thread: lines in pieces, the boot line awaited,
//! a probe that goes away mid-run noted in the log (the lines before it kept), nothing left
//! unread at the end.
mod support;

use std::path::PathBuf;
use std::time::{Duration, Instant};

use rig_bench::rtt_log::{BootError, RttBoardLog};
use rig_probe::defmt_log::RttLog;
use rig_probe::{Chip, Elf, FakeProbe};
use rig_qemu::LineSource;
use rig_scenario::run::host::BoardLog;
use support::defmt_frames::{frame, mf_boot_then_alive, Arg};

fn mf() -> PathBuf {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../firmware/target/lpc/thumbv7m-none-eabi/release/mf");
    assert!(path.exists(), "build it: just firmware-lpc");
    path
}

fn start(fake: FakeProbe) -> RttBoardLog {
    let log = RttLog::new(&Elf::read(&mf()).unwrap(), Instant::now()).unwrap();
    RttBoardLog::start("mf1", Box::new(fake), log).unwrap()
}

#[test]
fn a_probe_that_goes_away_mid_run_is_noted_where_the_log_stops() {
    let fake = FakeProbe::new(Chip::Lpc1769)
        .unwrap()
        .with_rtt(mf_boot_then_alive(&mf()), 3)
        .with_rtt_lost_at_end();
    let mut log = start(fake);
    let boot = log.wait_for_boot(Duration::from_secs(5)).unwrap();
    assert!(boot.last().unwrap().message.starts_with("boot board=MF"));
    let mut rest = Vec::new();
    for _ in 0..200 {
        rest.extend(log.poll());
        if rest.iter().any(|l| l.source == LineSource::Rig) {
            break;
        }
        std::thread::sleep(Duration::from_millis(10));
    }
    rest.extend(log.finish());
    assert_eq!(rest.len(), 2, "{rest:?}");
    assert_eq!(rest[0].message, "alive uptime_ms=1000");
    assert_eq!(rest[1].source, LineSource::Rig);
    assert!(
        rest[1]
            .message
            .starts_with("the RTT log stopped here: no debug probe is attached"),
        "{}",
        rest[1]
    );
    assert!(log.lost());
}

#[test]
fn a_board_that_logs_no_boot_line_is_reported_with_what_it_logged() {
    let stream = frame(&mf(), "alive uptime_ms={=u32}", 7, &[Arg::U32(7)]);
    let fake = FakeProbe::new(Chip::Lpc1769).unwrap().with_rtt(stream, 64);
    let mut log = start(fake);
    let err = log.wait_for_boot(Duration::from_millis(300)).unwrap_err();
    assert!(
        matches!(&err, BootError::NoBoot { log, .. } if log == "alive uptime_ms=7"),
        "{err:?}"
    );
    // Nothing more, and finishing joins the reader.
    assert!(log.finish().is_empty());
}
