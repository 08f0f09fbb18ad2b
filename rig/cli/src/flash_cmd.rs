//! `rig flash ELF --chip lpc1769|lpc1347 [--probe VID:PID[:SERIAL]] [--board mf|ia|power]`:
//! checks the image against the chip and board before any probe is opened, then flashes it
//! through probe-rs with our target description, with progress bars, and lets it run.
use std::{path::PathBuf, process::ExitCode};

use rig_probe::{Board, Chip, Elf, FlashImage, MemoryLayout, ProbeRsProbe, Selector};

use crate::flash_bars::Bars;

/// Arguments of `rig flash`.
#[derive(clap::Args)]
pub struct FlashArgs {
    /// The board image (e.g. firmware/target/lpc/thumbv7m-none-eabi/release/mf).
    pub elf: PathBuf,
    /// The chip on the board: lpc1769 (IA, MF) or lpc1347 (power).
    #[arg(long)]
    pub chip: Chip,
    /// Which probe, when several are attached (`rig bench list` shows them).
    #[arg(long, value_name = "VID:PID[:SERIAL]")]
    pub probe: Option<Selector>,
    /// The board the image must be for: ia, mf or power.
    #[arg(long)]
    pub board: Option<Board>,
}

/// The image checked for `chip` (and `board`): nothing touches a probe before this passes.
pub fn checked_image(
    elf: &std::path::Path,
    chip: Chip,
    board: Option<Board>,
) -> Result<FlashImage, String> {
    let elf = Elf::read(elf).map_err(|e| e.to_string())?;
    let layout = MemoryLayout::of(chip).map_err(|e| e.to_string())?;
    FlashImage::check(&elf, chip, board, &layout).map_err(|e| e.to_string())
}

pub fn run(args: FlashArgs) -> Result<ExitCode, String> {
    let image = checked_image(&args.elf, args.chip, args.board)?;
    let mut probe =
        ProbeRsProbe::open(args.probe.as_ref(), args.chip).map_err(|e| e.to_string())?;
    let mut bars = Bars::new();
    let report =
        rig_probe::flash_and_run(&mut probe, &image, &mut bars).map_err(|e| e.to_string())?;
    println!(
        "flashed {} ({} bytes, {} sectors erased, {} pages) on the {}; running",
        args.elf.display(),
        report.bytes,
        report.sectors_erased,
        report.pages_programmed,
        report.chip
    );
    Ok(ExitCode::SUCCESS)
}
