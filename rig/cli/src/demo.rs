//! `rig demo`: the three boards side by side in QEMU, their logs interleaved.
use std::process::ExitCode;
use std::sync::Arc;
use std::time::{Duration, Instant};

use rig_qemu::{BoardConfig, Firmware, QemuBoard, Straps};

use crate::firmware_dir::board_elf;
use crate::stop::StopFlag;

/// Arguments of `rig demo`.
#[derive(clap::Args)]
pub struct DemoArgs {
    /// How long to run, in seconds of host time.
    #[arg(long, default_value_t = 5.0)]
    pub seconds: f64,
    /// The MF board's address (its address switches).
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u8).range(1..=15))]
    pub mf_address: u8,
}

pub fn run(args: DemoArgs) -> Result<ExitCode, String> {
    let stop = StopFlag::install()?;
    let plan = [
        ("ia", "ia", Straps::default()),
        (
            "mf",
            &*format!("mf{}", args.mf_address),
            Straps {
                address_switches: args.mf_address,
                jumpers: 0,
            },
        ),
        ("power", "power", Straps::default()),
    ];
    let mut boards = Vec::new();
    for (elf, name, straps) in plan {
        let firmware = Arc::new(Firmware::load(board_elf(elf)).map_err(|e| e.to_string())?);
        let config = BoardConfig {
            straps,
            ..BoardConfig::new(name)
        };
        let mut board = QemuBoard::spawn(firmware, &config).map_err(|e| e.to_string())?;
        board.drain_untaken_uarts();
        boards.push(board);
    }
    eprintln!(
        "rig demo: IA, MF (address {}) and power board booting in QEMU for {} s; Ctrl-C to stop",
        args.mf_address, args.seconds
    );
    let deadline = Instant::now() + Duration::from_secs_f64(args.seconds);
    while Instant::now() < deadline && !stop.is_set() {
        let mut idle = true;
        for board in &boards {
            while let Ok(line) = board.logs().try_recv() {
                println!("{:<6} {line}", board.name());
                idle = false;
            }
        }
        if idle {
            std::thread::sleep(Duration::from_millis(10));
        }
    }
    for board in &mut boards {
        board.stop();
    }
    eprintln!("rig demo: stopped all boards");
    Ok(ExitCode::SUCCESS)
}
