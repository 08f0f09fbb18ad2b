//! `rig ax12 --port PATH --ids 7,8`: the rig's AX-12 models served on a serial port, so a real
//! MF board on the bench drives emulated servos through a USB half-duplex adapter. Runs on
//! host time until Ctrl-C, then prints what it served.
use std::path::PathBuf;
use std::process::ExitCode;

use rig_bench::ax12_server::Ax12Server;
use rig_bench::serial::{self, LowLatency, SerialSettings};

use crate::stop::StopFlag;

/// Arguments of `rig ax12`.
#[derive(clap::Args)]
pub struct Ax12Args {
    /// The serial port of the AX-12 bus adapter (`/dev/ttyUSB0`, `/dev/serial/by-id/...`).
    #[arg(long)]
    pub port: PathBuf,
    /// Dynamixel IDs of the servos to emulate (`7,8`).
    #[arg(long, value_delimiter = ',', required = true, value_parser = clap::value_parser!(u8).range(0..=253))]
    pub ids: Vec<u8>,
    /// Baud rate (the AX-12's factory setting is 1 000 000).
    #[arg(long, default_value_t = 1_000_000)]
    pub baud: u32,
    /// Start positions, `ID=POSITION` (0-1023; default 512).
    #[arg(long = "position", value_parser = parse_position)]
    pub positions: Vec<(u8, u16)>,
    /// The adapter hears its own transmission (half-duplex on one wire): drop the echo.
    #[arg(long)]
    pub echo: bool,
    /// Drive RTS as the transceiver's driver enable (kernel RS485 mode).
    #[arg(long)]
    pub rts_driver_enable: bool,
}

fn parse_position(s: &str) -> Result<(u8, u16), String> {
    let (id, pos) = s
        .split_once('=')
        .ok_or_else(|| format!("`{s}`: expected ID=POSITION, e.g. 7=512"))?;
    let id: u8 = id.trim().parse().map_err(|e| format!("`{s}`: ID: {e}"))?;
    let pos: u16 = pos
        .trim()
        .parse()
        .map_err(|e| format!("`{s}`: position: {e}"))?;
    if pos > 1023 {
        return Err(format!("`{s}`: an AX-12 position is 0-1023"));
    }
    Ok((id, pos))
}

pub fn run(args: Ax12Args) -> Result<ExitCode, String> {
    if let Some((_, id)) = args
        .ids
        .iter()
        .enumerate()
        .find(|(k, id)| args.ids[..*k].contains(id))
    {
        return Err(format!(
            "--ids: servo {id} is listed twice (two servos with one ID would answer together)"
        ));
    }
    if let Some((id, _)) = args.positions.iter().find(|(id, _)| !args.ids.contains(id)) {
        return Err(format!(
            "--position {id}=...: servo {id} is not in --ids {:?}",
            args.ids
        ));
    }
    let mut bus = emulators::Ax12Bus::new();
    for &id in &args.ids {
        let position = args
            .positions
            .iter()
            .find(|(i, _)| *i == id)
            .map_or(512, |(_, p)| *p);
        bus.add(emulators::Ax12::with_position(id, position));
    }
    let settings = SerialSettings {
        rts_driver_enable: args.rts_driver_enable,
        ..SerialSettings::new(&args.port, args.baud)
    };
    let mut opened = serial::open(&settings).map_err(|e| e.to_string())?;
    let latency = match &opened.low_latency {
        LowLatency::On => "low latency on".to_string(),
        LowLatency::NotAsked => "low latency not asked".to_string(),
        LowLatency::Unsupported(why) => format!("no low-latency setting ({why})"),
    };
    let stop = StopFlag::install()?;
    eprintln!(
        "rig ax12: serving AX-12 {:?} on {} at {} baud 8N1 ({latency}{}); Ctrl-C stops",
        args.ids,
        args.port.display(),
        args.baud,
        if args.echo { ", echo dropped" } else { "" }
    );
    let mut server = Ax12Server::new(bus, args.echo);
    let result = server.serve(&mut opened.port, &args.port, &stop.flag());
    let s = server.stats();
    println!(
        "rig ax12: {} bytes in, {} status packets ({} bytes) out, {} echo bytes dropped, {} decode errors",
        s.bytes_in,
        s.replies,
        s.bytes_out,
        s.echo_dropped,
        server.bus().decode_errors().len()
    );
    for st in server.bus().servos() {
        println!(
            "  servo {}: present position {}, goal {}",
            st.id, st.present_position, st.goal_position
        );
    }
    result.map_err(|e| e.to_string())?;
    Ok(ExitCode::SUCCESS)
}
