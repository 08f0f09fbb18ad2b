//! `rig demo`: the seed scenario end to end, with a short human summary.
//!
//! Two MF boards run the real firmware in QEMU (addresses 1 and 3); the emulated IA polls
//! them and broadcasts the seed's `Move_3_Servos(12, 12546, 0, 17, 512, 200, 38, 125, 300,
//! 1000)`; the rig's servo models move and the run is checked against the spec's expectations.
use std::fmt::Write as _;
use std::path::PathBuf;
use std::process::ExitCode;

use rig_scenario::spec::ServoKind;
use rig_scenario::{Report, Scenario};

use crate::run_cmd::{once, Tuning};
use crate::stop::StopFlag;

/// Arguments of `rig demo`.
#[derive(clap::Args)]
pub struct DemoArgs {
    /// The scenario to show (default: this checkout's specs/servo-move-seed.toml).
    #[arg(long)]
    pub spec: Option<PathBuf>,
    /// Where the run's trace, logs and report go.
    #[arg(long, default_value = "runs/demo")]
    pub out: PathBuf,
}

pub fn run(args: DemoArgs) -> Result<ExitCode, String> {
    let spec = args.spec.unwrap_or_else(|| {
        PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../specs/servo-move-seed.toml")
    });
    let scenario = Scenario::load(&spec).map_err(|e| e.to_string())?;
    let stop = StopFlag::install()?;
    println!("rig demo: {}", scenario.description);
    let report = once(&scenario, &args.out, &stop, Tuning::default())?;
    print!("{}", human_summary(&scenario, &report, &args.out));
    Ok(if report.passed {
        ExitCode::SUCCESS
    } else {
        ExitCode::FAILURE
    })
}

fn human_summary(scenario: &Scenario, report: &Report, out: &std::path::Path) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "\nServos:");
    let moved: Vec<u8> = report.arrivals.iter().flatten().map(|a| a.id).collect();
    for a in report.arrivals.iter().flatten() {
        let Some(servo) = scenario.servos.iter().find(|s| s.id == a.id) else {
            continue;
        };
        let (kind, unit) = match servo.kind {
            ServoKind::Pwm => ("PWM  ", " (0.1 µs pulse)"),
            ServoKind::Ax12 => ("AX-12", ""),
        };
        let when = a.after_ms.map_or("did NOT arrive".to_string(), |t| {
            format!("arrived {t:.1} ms after the order")
        });
        let _ = writeln!(
            s,
            "  servo {:>2}  {kind} on board {}  {:>5} -> {:<5}{unit:<15}  {when}",
            a.id,
            a.id / 10,
            servo.initial,
            a.destination
        );
    }
    let still: Vec<String> = scenario
        .servos
        .iter()
        .filter(|s| !moved.contains(&s.id))
        .map(|s| s.id.to_string())
        .collect();
    if !still.is_empty() {
        let stayed = still.iter().all(|id| {
            let name = format!("servo {id} does not move");
            report.assertions.iter().any(|a| a.name == name && a.passed)
        });
        let how = if stayed {
            "stayed still"
        } else {
            "see the report"
        };
        let _ = writeln!(s, "  servos {} (not in the order): {how}", still.join(", "));
    }
    let _ = writeln!(
        s,
        "Answer latency on the wire (end of the poll's stop bit to the answer's start bit, virtual clock, budget 500 µs):"
    );
    for (node, l) in &report.latency {
        let own = report
            .firmware_latency
            .get(node)
            .map_or(String::new(), |f| {
                format!("; the board's own timer says median {:.0} µs", f.median_us)
            });
        let _ = writeln!(
            s,
            "  {node}: {} answers, min {:.1} / median {:.1} / p99 {:.1} / max {:.1} µs{own}",
            l.count, l.min_us, l.median_us, l.p99_us, l.max_us
        );
    }
    let b = &report.bus;
    let _ = writeln!(
        s,
        "Bus: {} frames, {} polls, {} timeouts, {} decode errors, {} collisions",
        b.frames, b.polls, b.timeouts, b.decode_errors, b.collisions
    );
    let c = &report.clock;
    let _ = writeln!(
        s,
        "Clock: one virtual clock for the boards and the rig ({} ns resolution, worst byte delivery error {} ns); {:.2} s of virtual time in {:.2} s, {:.2}x real time",
        c.resolution_ns, c.delivery_error_max_ns, c.virtual_s, c.wall_s, c.real_time_factor
    );
    let failed: Vec<&str> = report
        .assertions
        .iter()
        .filter(|a| !a.passed)
        .map(|a| a.name.as_str())
        .collect();
    let verdict = if report.passed {
        format!("PASSED ({} assertions)", report.assertions.len())
    } else {
        format!("FAILED: {}", failed.join("; "))
    };
    let _ = writeln!(s, "Result: {verdict}");
    let _ = writeln!(
        s,
        "Run directory: {} (report.html, report.json, bus.vcd, frames.jsonl, trace.jsonl, golden.txt, servos.csv, logs/)",
        out.display()
    );
    let _ = writeln!(
        s,
        "Tip: `rig tap` in another terminal prints the bus live while a scenario runs."
    );
    s
}
