//! `rig qemu ELF`: boot one board and print its log until it exits or the user stops it.
use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::Arc;
use std::time::{Duration, Instant};

use rig_qemu::{
    BoardConfig, Drift, Exit, Firmware, LineSource, LogLine, QemuBoard, Straps, Timing,
};

use crate::stop::StopFlag;

/// Arguments of `rig qemu`.
#[derive(clap::Args)]
pub struct QemuArgs {
    /// The firmware ELF (e.g. firmware/target/thumbv7m-none-eabi/release/mf).
    pub elf: PathBuf,
    /// MF board address, as its 4 address switches would set it (1..=15).
    #[arg(long, value_parser = clap::value_parser!(u8).range(0..=15))]
    pub address: Option<u8>,
    /// Jumper bits (IA: bit 0 = big robot, bit 1 = team colour).
    #[arg(long, default_value_t = 0)]
    pub jumpers: u8,
    /// Let guest time run free (`-icount align=off,sleep=off`) instead of tracking host time.
    #[arg(long, conflicts_with = "host_clock")]
    pub free_running: bool,
    /// No `-icount`: guest time is the host's clock, as a real board's is its crystal.
    #[arg(long)]
    pub host_clock: bool,
    /// Stop after this many seconds of host time (default: run until the firmware exits or
    /// Ctrl-C).
    #[arg(long)]
    pub seconds: Option<f64>,
}

pub fn run(args: QemuArgs) -> Result<ExitCode, String> {
    let stop = StopFlag::install()?;
    let firmware = Arc::new(Firmware::load(&args.elf).map_err(|e| e.to_string())?);
    let name = args
        .elf
        .file_stem()
        .map_or("board".into(), |s| s.to_string_lossy().into_owned());
    let config = BoardConfig {
        straps: Straps {
            address_switches: args.address.unwrap_or(0),
            jumpers: args.jumpers,
        },
        timing: if args.free_running {
            Timing::FreeRunning
        } else if args.host_clock {
            Timing::HostClock
        } else {
            Timing::Realtime
        },
        ..BoardConfig::new(name)
    };
    let mut board = QemuBoard::spawn(firmware, &config).map_err(|e| e.to_string())?;
    board.drain_untaken_uarts();
    eprintln!(
        "rig: booting {} in QEMU (-icount {}); Ctrl-C to stop",
        args.elf.display(),
        config.timing.icount()
    );
    let deadline = args
        .seconds
        .map(|s| Instant::now() + Duration::from_secs_f64(s));
    let mut first: Option<LogLine> = None;
    let mut last: Option<LogLine> = None;
    let exit = loop {
        match board.logs().recv_timeout(Duration::from_millis(20)) {
            Ok(line) => {
                println!("{line}");
                if line.source == LineSource::Firmware && line.guest_us.is_some() {
                    if first.is_none() {
                        first = Some(line.clone());
                    }
                    last = Some(line);
                }
                continue;
            }
            Err(std::sync::mpsc::RecvTimeoutError::Disconnected) => {
                // The log stream closed: QEMU is exiting.
                break wait_exit(&mut board);
            }
            Err(std::sync::mpsc::RecvTimeoutError::Timeout) => {}
        }
        if stop.is_set() || deadline.is_some_and(|d| Instant::now() >= d) {
            break board.stop();
        }
    };
    if let Some(first) = &first {
        eprintln!(
            "rig: first decoded line {:.0} ms after QEMU start",
            first.host_us as f64 / 1e3
        );
    }
    if let Some(drift) = first
        .as_ref()
        .zip(last.as_ref())
        .and_then(|(f, l)| Drift::between(f, l))
    {
        eprintln!("rig: {drift}");
    }
    Ok(match exit {
        Exit::Code(0) | Exit::Stopped => {
            eprintln!("rig: {} stopped", board.name());
            ExitCode::SUCCESS
        }
        Exit::Code(code) => {
            eprintln!("rig: firmware exited with code {code}");
            ExitCode::from(u8::try_from(code).unwrap_or(1).max(1))
        }
    })
}

fn wait_exit(board: &mut QemuBoard) -> Exit {
    let deadline = Instant::now() + Duration::from_secs(2);
    while Instant::now() < deadline {
        if let Some(exit) = board.try_exit() {
            return exit;
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    board.stop()
}
