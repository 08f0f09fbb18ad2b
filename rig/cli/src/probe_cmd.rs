//! `rig probe gen-target --chip lpc1769|lpc1347 --algo ELF [--out FILE]`: writes the chip
//! family's probe-rs target description from its flash algorithm (`just flash-algos`); the
//! checked-in `rig/probe/targets/*.yaml` is its output (`just bless` regenerates it).
use std::{path::PathBuf, process::ExitCode};

use rig_probe::Chip;

/// Arguments of `rig probe`.
#[derive(clap::Args)]
pub struct ProbeArgs {
    #[command(subcommand)]
    pub command: ProbeCommand,
}

/// `rig probe` subcommands.
#[derive(clap::Subcommand)]
pub enum ProbeCommand {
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
