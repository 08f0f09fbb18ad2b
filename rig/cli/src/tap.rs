//! `rig tap`: print the live decoded bus of a running scenario, from another terminal.
use std::process::ExitCode;
use std::time::Duration;

use bus_protocol::Decoder;
use fabric::{Fabric, RunName, Topic, WaitPolicy, WireSample};

/// Arguments of `rig tap`.
#[derive(clap::Args)]
pub struct TapArgs {
    /// The run to tap (its scenario name); default: the only live run.
    #[arg(long)]
    pub run: Option<String>,
    /// Also print every wire byte.
    #[arg(long)]
    pub bytes: bool,
    /// Stop after this many decoded frames (default: until the run ends or Ctrl-C).
    #[arg(long)]
    pub frames: Option<u64>,
}

pub fn run(args: TapArgs) -> Result<ExitCode, String> {
    let name = match args.run {
        Some(n) => n,
        None => {
            let runs = fabric::list_runs().map_err(|e| e.to_string())?;
            match runs.as_slice() {
                [one] => one.run.as_str().to_string(),
                [] => return Err("no live run to tap (start one with `rig run SPEC`)".into()),
                many => {
                    let names: Vec<String> =
                        many.iter().map(|r| r.run.as_str().to_string()).collect();
                    return Err(format!(
                        "several live runs: {}; pick one with --run",
                        names.join(", ")
                    ));
                }
            }
        }
    };
    let run = RunName::new(&name).map_err(|e| e.to_string())?;
    let fab = Fabric::open(&run, "tap").map_err(|e| e.to_string())?;
    let desc = fab.describe_run(&run).map_err(|e| e.to_string())?;
    let sub = fab
        .subscriber::<WireSample>(&Topic::Wire)
        .map_err(|e| e.to_string())?
        .with_policy(WaitPolicy::RELAXED);
    eprintln!(
        "rig tap: {} ({} baud), nodes {:?}; Ctrl-C to stop",
        name, desc.baud, desc.nodes
    );
    let mut decoders: Vec<Decoder> = Vec::new();
    let mut frames = 0u64;
    while !fab.termination_requested() && args.frames.is_none_or(|n| frames < n) {
        let Some(sample) = sub
            .recv_timeout(Duration::from_millis(200))
            .map_err(|e| e.to_string())?
        else {
            if fabric::list_runs()
                .map(|r| r.iter().all(|d| d.run.as_str() != name))
                .unwrap_or(false)
            {
                eprintln!("rig tap: the run ended");
                break;
            }
            continue;
        };
        let node = sample.node as usize;
        while decoders.len() <= node {
            decoders.push(Decoder::new());
        }
        let label = desc.node_label(sample.node);
        let t = sample.start_ns as f64 / 1e6;
        if args.bytes {
            println!("{t:>12.3} ms {label:<6} {:02x}", sample.line);
        }
        for result in decoders[node].events(&[sample.line]) {
            frames += 1;
            match result {
                Ok(frame) => println!(
                    "{t:>12.3} ms {label:<6} {:#04x}->{:#04x} {}",
                    frame.src.raw(),
                    frame.dst.raw(),
                    frame.message
                ),
                Err(e) => println!("{t:>12.3} ms {label:<6} ERROR {e}"),
            }
        }
    }
    Ok(ExitCode::SUCCESS)
}
