//! `rig`: the hardware-in-the-loop rig's command line.
use std::process::ExitCode;

use clap::{Parser, Subcommand};

mod ax12_cmd;
mod bench_cmd;
mod demo;
mod firmware_dir;
mod flash_bars;
mod flash_cmd;
mod probe_cmd;
mod qemu_cmd;
mod record_cmd;
mod replay_cmd;
mod report_cmd;
mod rtt_cmd;
mod run_cmd;
mod size;
mod stop;
mod sweep_cmd;
mod tap;

/// The robot's hardware-in-the-loop rig.
#[derive(Parser)]
#[command(version, about, long_about = None)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Boot one firmware ELF in QEMU and show its decoded defmt log (also the cargo runner
    /// of the firmware workspace).
    Qemu(qemu_cmd::QemuArgs),
    /// Run the seed servo scenario end to end and summarise it.
    Demo(demo::DemoArgs),
    /// Run a scenario spec (QEMU boards, emulated boards, plant) and check its expectations.
    Run(run_cmd::RunArgs),
    /// Run a scenario over seeded variations (start pose, e-stop time) into one table;
    /// `--shard K/N` runs one slice, for a CI matrix.
    Sweep(sweep_cmd::SweepArgs),
    /// Join the slices of a sharded sweep into one table.
    SweepMerge(sweep_cmd::MergeArgs),
    /// Rebuild a run directory's bus.vcd and report.html (and JUnit XML with --junit).
    Report(report_cmd::ReportArgs),
    /// Print the live decoded bus of a running scenario (from another terminal).
    Tap(tap::TapArgs),
    /// Flash and static RAM of board images against their budgets.
    Size(size::SizeArgs),
    /// Serve emulated AX-12 servos on a serial port, for a real MF board on the bench.
    Ax12(ax12_cmd::Ax12Args),
    /// Record the bus from a serial adapter into a run directory (trace, frames, reports).
    Record(record_cmd::RecordArgs),
    /// Play one side of a recorded trace against firmware (QEMU or the bench) and compare
    /// the answers frame by frame.
    Replay(replay_cmd::ReplayArgs),
    /// What a bench can use on this machine (`rig bench list`: serial ports and debug probes).
    Bench(bench_cmd::BenchArgs),
    /// Flash a board image through a debug probe (checked against the chip and board first).
    Flash(flash_cmd::FlashArgs),
    /// Print a running board's defmt log over RTT through a debug probe, until Ctrl-C.
    Rtt(rtt_cmd::RttArgs),
    /// Debug-probe tooling: `identify` (which chip answers), `reset`, `halt`, `gen-target` (the
    /// LPC target descriptions).
    Probe(probe_cmd::ProbeArgs),
}

fn main() -> ExitCode {
    tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_env("RIG_LOG")
                // probe-rs warns for every USB backend on a machine without USB; its errors stay.
                .unwrap_or_else(|_| "warn,probe_rs=error".into()),
        )
        .with_writer(std::io::stderr)
        .init();
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Qemu(args) => qemu_cmd::run(args),
        Command::Demo(args) => demo::run(args),
        Command::Size(args) => size::run(args),
        Command::Run(args) => run_cmd::run(args),
        Command::Sweep(args) => sweep_cmd::run(args),
        Command::SweepMerge(args) => sweep_cmd::merge(args),
        Command::Tap(args) => tap::run(args),
        Command::Report(args) => report_cmd::run(args),
        Command::Ax12(args) => ax12_cmd::run(args),
        Command::Record(args) => record_cmd::run(args),
        Command::Bench(args) => bench_cmd::run(args),
        Command::Replay(args) => replay_cmd::run(args),
        Command::Flash(args) => flash_cmd::run(args),
        Command::Rtt(args) => rtt_cmd::run(args),
        Command::Probe(args) => probe_cmd::run(args),
    };
    match result {
        Ok(code) => code,
        Err(message) => {
            eprintln!("rig: error: {message}");
            ExitCode::from(2)
        }
    }
}
