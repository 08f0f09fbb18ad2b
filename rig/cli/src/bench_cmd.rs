//! `rig bench list`: what a bench can use on this machine: its serial ports (USB-RS485 and
//! half-duplex AX-12 adapters), with their stable names, and its debug probes (probe-rs), with
//! the ids `--probe VID:PID[:SERIAL]` takes.
use std::process::ExitCode;

/// Arguments of `rig bench`.
#[derive(clap::Args)]
pub struct BenchArgs {
    #[command(subcommand)]
    pub command: BenchCommand,
}

/// `rig bench` subcommands.
#[derive(clap::Subcommand)]
pub enum BenchCommand {
    /// List the serial ports (the paths `rig ax12 --port` and `rig record --port` take) and
    /// the debug probes (the ids `rig flash --probe` takes).
    List,
}

pub fn run(args: BenchArgs) -> Result<ExitCode, String> {
    match args.command {
        BenchCommand::List => {
            let ports = rig_bench::serial::ports()
                .map_err(|e| format!("listing the serial ports (/sys/class/tty): {e}"))?;
            println!("serial ports:");
            if ports.is_empty() {
                println!(
                    "  none (a USB adapter shows as /dev/ttyUSB* or /dev/ttyACM* once plugged in)"
                );
            }
            for p in &ports {
                let stable = p
                    .by_id
                    .as_ref()
                    .map_or(String::new(), |l| format!("  {}", l.display()));
                println!("  {:<14} {}{stable}", p.path.display(), p.kind);
            }
            let probes = rig_probe::list_probes();
            println!("debug probes:");
            if probes.is_empty() {
                println!(
                    "  none (a CMSIS-DAP, ST-Link or J-Link probe shows here once plugged in and readable by you)"
                );
            }
            for p in &probes {
                println!("  {p}");
            }
            Ok(ExitCode::SUCCESS)
        }
    }
}
