//! `rig record --port PATH --out DIR`: capture the bus from a serial adapter into a run
//! directory of the QEMU runs' format (trace, frames, golden, report, VCD, HTML), on host time,
//! until Ctrl-C or the port goes away.
use std::path::PathBuf;
use std::process::ExitCode;

use rig_bench::serial::{self, LowLatency, SerialSettings};

use crate::stop::StopFlag;

/// Arguments of `rig record`.
#[derive(clap::Args)]
pub struct RecordArgs {
    /// The serial port of the bus adapter (`/dev/ttyUSB0`, `/dev/serial/by-id/...`).
    #[arg(long)]
    pub port: PathBuf,
    /// Baud rate of the bus.
    #[arg(long, default_value_t = 1_000_000)]
    pub baud: u32,
    /// The run directory to write.
    #[arg(long, default_value = "runs/record")]
    pub out: PathBuf,
}

pub fn run(args: RecordArgs) -> Result<ExitCode, String> {
    let mut opened =
        serial::open(&SerialSettings::new(&args.port, args.baud)).map_err(|e| e.to_string())?;
    if let LowLatency::Unsupported(why) = &opened.low_latency {
        eprintln!(
            "rig record: warning: {}: no low-latency setting ({why}): wire times may be late by up to 16 ms",
            args.port.display()
        );
    }
    let stop = StopFlag::install()?;
    eprintln!(
        "rig record: recording {} at {} baud 8N1 into {} (host clock); Ctrl-C stops",
        args.port.display(),
        args.baud,
        args.out.display()
    );
    let r = rig_bench::record::record(
        &mut opened.port,
        &args.port,
        args.baud,
        &args.out,
        &stop.flag(),
    )
    .map_err(|e| e.to_string())?;
    println!(
        "rig record: {} bytes, {} frames, {} decode errors in {:.1} ms of host time",
        r.bytes,
        r.frames,
        r.decode_errors,
        r.seconds * 1e3
    );
    println!(
        "run directory: {} (report.html, bus.vcd, trace.jsonl, frames.jsonl, golden.txt)",
        args.out.display()
    );
    Ok(ExitCode::SUCCESS)
}
