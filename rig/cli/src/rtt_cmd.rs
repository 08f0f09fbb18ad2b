//! `rig rtt ELF [--probe VID:PID[:SERIAL]] [--chip ...]`: attaches to the running board, finds
//! the image's RTT control block (`_SEGGER_RTT`) and prints its decoded defmt log until Ctrl-C.
use std::{path::PathBuf, process::ExitCode};

use rig_probe::{defmt_log, Chip, Elf, ProbeRsProbe, Selector};

use crate::stop::StopFlag;

/// Arguments of `rig rtt`.
#[derive(clap::Args)]
pub struct RttArgs {
    /// The image running on the board (its defmt table and RTT control block).
    pub elf: PathBuf,
    /// Which probe, when several are attached.
    #[arg(long, value_name = "VID:PID[:SERIAL]")]
    pub probe: Option<Selector>,
    /// The chip; by default the one the image was built for (its RIG_BOARD_ID).
    #[arg(long)]
    pub chip: Option<Chip>,
}

/// The chip `elf` was built for, from its identity.
fn image_chip(elf: &Elf) -> Result<Chip, String> {
    let id = elf.board_id().ok_or_else(|| {
        format!(
            "{} carries no board identity (RIG_BOARD_ID): pass --chip lpc1769|lpc1347",
            elf.path().display()
        )
    })?;
    Chip::ALL
        .into_iter()
        .find(|c| c.name() == id.chip)
        .ok_or_else(|| {
            format!(
                "{} was built for the {} chip, which no probe reaches: pass an LPC image (just firmware-lpc)",
                elf.path().display(),
                id.chip
            )
        })
}

pub fn run(args: RttArgs) -> Result<ExitCode, String> {
    let elf = Elf::read(&args.elf).map_err(|e| e.to_string())?;
    if elf.rtt_control_block().is_none() {
        return Err(rig_probe::ProbeError::NoRtt {
            path: args.elf.clone(),
        }
        .to_string());
    }
    let chip = match args.chip {
        Some(chip) => chip,
        None => image_chip(&elf)?,
    };
    let stop = StopFlag::install()?;
    let mut probe = ProbeRsProbe::open(args.probe.as_ref(), chip).map_err(|e| e.to_string())?;
    let stats = defmt_log::stream(
        &mut probe,
        &elf,
        |line| println!("{line}"),
        || !stop.is_set(),
        false,
    )
    .map_err(|e| e.to_string())?;
    eprintln!(
        "rig rtt: {} frames, {} bytes, {} malformed",
        stats.frames, stats.bytes, stats.malformed
    );
    Ok(ExitCode::SUCCESS)
}
