//! `match-sim`: one robot's strategy through a 90 s match (see the library's docs).
use clap::{Parser, ValueEnum};
use match_sim::{run, SimConfig};
use std::io::Write as _;
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(Debug, Clone, Copy, ValueEnum)]
enum ColourArg {
    Yellow,
    Green,
}

/// Plays the IA's strategy through a whole match, our robot being the MF board's motion
/// control driving the rig's chassis model, against a scripted opponent; writes actions.log
/// and match.svg into the output directory.
#[derive(Debug, Parser)]
#[command(name = "match-sim", version)]
struct Args {
    /// Seed of the opponent's script (same seed, same files).
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Our team colour.
    #[arg(long, value_enum, default_value_t = ColourArg::Yellow)]
    colour: ColourArg,
    /// Play without an opponent.
    #[arg(long)]
    no_opponent: bool,
    /// Output directory (created if missing).
    #[arg(long, short)]
    out: PathBuf,
}

fn main() -> ExitCode {
    let args = Args::parse();
    let config = SimConfig {
        seed: args.seed,
        colour: match args.colour {
            ColourArg::Yellow => strategy::Colour::Yellow,
            ColourArg::Green => strategy::Colour::Green,
        },
        opponent: !args.no_opponent,
        out_dir: args.out,
    };
    match run(&config) {
        Ok(r) => {
            // A closed stdout (`| head`) is not an error of the simulation.
            let mut out = std::io::stdout().lock();
            let _ = writeln!(
                out,
                "score {} · done {} · interruptions {} · stops {} · closest approach {} mm",
                r.score,
                r.done.join(", "),
                r.interruptions,
                r.stops,
                r.closest_mm
            );
            for f in &r.files {
                let _ = writeln!(out, "wrote {}", f.display());
            }
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("match-sim: {e}");
            ExitCode::FAILURE
        }
    }
}
