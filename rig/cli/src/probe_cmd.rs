//! `rig probe identify --chip lpc1769|lpc1347 [--probe VID:PID[:SERIAL]]`: attaches and says
//! what answers (core, part) or why it is not the chip; the board is then reset and left
//! running (the part-ID call runs the boot ROM on the halted core).
//!
//! `rig probe reset --chip ... [--halt]` resets the board (and lets it run, or keeps it halted
//! at its reset vector); `rig probe halt --chip ...` stops the core where it is.
//!
//! `rig probe gen-target --chip lpc1769|lpc1347 --algo ELF [--out FILE]`: writes the chip
//! family's probe-rs target description from its flash algorithm (`just flash-algos`); the
//! checked-in `rig/probe/targets/*.yaml` is its output (`just bless` regenerates it).
use std::{path::PathBuf, process::ExitCode};

use rig_probe::{BoardProbe, Chip, ProbeRsProbe, Selector};

/// Arguments of `rig probe`.
#[derive(clap::Args)]
pub struct ProbeArgs {
    #[command(subcommand)]
    pub command: ProbeCommand,
}

/// `rig probe` subcommands.
#[derive(clap::Subcommand)]
pub enum ProbeCommand {
    /// Check that the probe reaches the chip: its core (CPUID) and its silicon (the boot ROM's
    /// part ID). The board is then reset and left running.
    Identify {
        /// The chip the board should carry: lpc1769 (IA, MF) or lpc1347 (power).
        #[arg(long)]
        chip: Chip,
        /// Which probe, when several are attached (`rig bench list` shows them).
        #[arg(long, value_name = "VID:PID[:SERIAL]")]
        probe: Option<Selector>,
    },
    /// Reset the board and let it run (with `--halt`: keep it halted at its reset vector).
    Reset {
        /// The chip on the board: lpc1769 (IA, MF) or lpc1347 (power).
        #[arg(long)]
        chip: Chip,
        /// Which probe, when several are attached (`rig bench list` shows them).
        #[arg(long, value_name = "VID:PID[:SERIAL]")]
        probe: Option<Selector>,
        /// Keep the core halted at the reset vector.
        #[arg(long)]
        halt: bool,
    },
    /// Halt the core where it is (a debugger can then attach).
    Halt {
        /// The chip on the board: lpc1769 (IA, MF) or lpc1347 (power).
        #[arg(long)]
        chip: Chip,
        /// Which probe, when several are attached (`rig bench list` shows them).
        #[arg(long, value_name = "VID:PID[:SERIAL]")]
        probe: Option<Selector>,
    },
    /// Generate a target description (YAML) from a flash algorithm ELF.
    GenTarget {
        /// The chip whose family to describe.
        #[arg(long)]
        chip: Chip,
        /// The flash algorithm ELF (firmware/target/flash-algo/thumbv7m-none-eabi/release/...).
        #[arg(long)]
        algo: PathBuf,
        /// Where to write it (default: standard output).
        #[arg(long)]
        out: Option<PathBuf>,
    },
}

pub fn run(args: ProbeArgs) -> Result<ExitCode, String> {
    match args.command {
        ProbeCommand::Reset { chip, probe, halt } => {
            let mut p = ProbeRsProbe::open(probe.as_ref(), chip).map_err(|e| e.to_string())?;
            if halt {
                p.reset().map_err(|e| e.to_string())?;
                println!("{chip}: reset, halted at the reset vector");
            } else {
                p.reset_and_run().map_err(|e| e.to_string())?;
                println!("{chip}: reset, running");
            }
            Ok(ExitCode::SUCCESS)
        }
        ProbeCommand::Halt { chip, probe } => {
            let mut p = ProbeRsProbe::open(probe.as_ref(), chip).map_err(|e| e.to_string())?;
            p.halt().map_err(|e| e.to_string())?;
            println!("{chip}: halted");
            Ok(ExitCode::SUCCESS)
        }
        ProbeCommand::Identify { chip, probe } => {
            let mut p = ProbeRsProbe::open(probe.as_ref(), chip).map_err(|e| e.to_string())?;
            let id = rig_probe::identify(&mut p).map_err(|e| e.to_string())?;
            p.reset_and_run().map_err(|e| e.to_string())?;
            println!("{chip}: {id}; reset, running");
            Ok(ExitCode::SUCCESS)
        }
        ProbeCommand::GenTarget { chip, algo, out } => {
            let elf = std::fs::read(&algo).map_err(|e| {
                format!(
                    "cannot read the flash algorithm {}: {e} (build it: just flash-algos)",
                    algo.display()
                )
            })?;
            let yaml = rig_probe::gen_target::family_yaml(chip, &elf)
                .map_err(|e| format!("{}: {e}", algo.display()))?;
            match out {
                Some(path) => std::fs::write(&path, yaml)
                    .map_err(|e| format!("cannot write {}: {e}", path.display()))?,
                None => print!("{yaml}"),
            }
            Ok(ExitCode::SUCCESS)
        }
    }
}
