//! One-way hop latency of a fabric service: a publisher thread sends `WireSample`s stamped with
//! `CLOCK_MONOTONIC` (`sent_mono_ns`), a subscriber thread receives them and records
//! `now - sent` in an HDR histogram.
//!
//! ```text
//! CARGO_TARGET_DIR=/work/target-hub cargo bench -p fabric --bench hop_latency -- \
//!     [--samples N] [--interval-us U] [--policy spin|default|low-latency|relaxed]
//! ```
//! `--policy` is the subscriber's wait policy (see `fabric::WaitPolicy`); default: all four in
//! turn. The publisher paces samples `--interval-us` apart (default 20 µs, two 1 Mbaud bus
//! characters), spinning between sends.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Barrier};
use std::time::Duration;

use fabric::{mono_now_ns, Fabric, RunName, Topic, WaitPolicy, WireSample};
use hdrhistogram::Histogram;

struct Args {
    samples: u64,
    interval_ns: u64,
    policies: Vec<(&'static str, WaitPolicy)>,
}

fn parse_args() -> Result<Args, String> {
    let mut a = Args {
        samples: 50_000,
        interval_ns: 20_000,
        policies: vec![
            ("spin", WaitPolicy::SPIN),
            ("low-latency", WaitPolicy::LOW_LATENCY),
            ("default", WaitPolicy::default()),
            ("relaxed", WaitPolicy::RELAXED),
        ],
    };
    let mut it = std::env::args().skip(1);
    while let Some(arg) = it.next() {
        let mut val = || it.next().ok_or_else(|| format!("{arg} needs a value"));
        match arg.as_str() {
            "--samples" => a.samples = val()?.parse().map_err(|e| format!("--samples: {e}"))?,
            "--interval-us" => {
                a.interval_ns = val()?
                    .parse::<u64>()
                    .map_err(|e| format!("--interval-us: {e}"))?
                    * 1_000
            }
            "--policy" => {
                let p = val()?;
                let policy = match p.as_str() {
                    "spin" => ("spin", WaitPolicy::SPIN),
                    "low-latency" => ("low-latency", WaitPolicy::LOW_LATENCY),
                    "default" => ("default", WaitPolicy::default()),
                    "relaxed" => ("relaxed", WaitPolicy::RELAXED),
                    other => return Err(format!("unknown policy `{other}`")),
                };
                a.policies = vec![policy];
            }
            "--bench" => {} // passed by `cargo bench`
            other => return Err(format!("unknown argument `{other}`")),
        }
    }
    Ok(a)
}

fn run_one(name: &str, policy: WaitPolicy, args: &Args) -> Result<(), String> {
    let run = RunName::unique("bench").map_err(|e| e.to_string())?;
    let ready = Arc::new(Barrier::new(2));
    let done = Arc::new(AtomicBool::new(false));
    let samples = args.samples;

    let sub_run = run.clone();
    let sub_ready = Arc::clone(&ready);
    let sub_done = Arc::clone(&done);
    let subscriber = std::thread::spawn(move || -> Result<(Histogram<u64>, u64), String> {
        let fab = Fabric::open(&sub_run, "bench-sub").map_err(|e| e.to_string())?;
        let sub = fab
            .subscriber::<WireSample>(&Topic::Wire)
            .map_err(|e| e.to_string())?
            .with_policy(policy);
        let mut hist =
            Histogram::<u64>::new_with_bounds(1, 60_000_000_000, 3).map_err(|e| e.to_string())?;
        sub_ready.wait();
        let mut got = 0u64;
        while got < samples {
            match sub
                .recv_timeout(Duration::from_millis(200))
                .map_err(|e| e.to_string())?
            {
                Some(s) => {
                    let now = mono_now_ns();
                    hist.saturating_record(now.saturating_sub(s.sent_mono_ns).max(1));
                    got += 1;
                }
                None if sub_done.load(Ordering::Acquire) => break,
                None => {}
            }
        }
        Ok((hist, got))
    });

    let fab = Fabric::open(&run, "bench-pub").map_err(|e| e.to_string())?;
    let publisher = fab
        .publisher::<WireSample>(&Topic::Wire)
        .map_err(|e| e.to_string())?;
    ready.wait();
    publisher
        .wait_for_subscribers(1, Duration::from_secs(10))
        .map_err(|e| e.to_string())?;
    let mut next = mono_now_ns();
    for i in 0..samples {
        while mono_now_ns() < next {
            std::hint::spin_loop();
        }
        next += args.interval_ns;
        let s = WireSample {
            start_ns: i,
            byte: i as u8,
            sent_mono_ns: mono_now_ns(),
            ..WireSample::default()
        };
        publisher.send(s).map_err(|e| e.to_string())?;
    }
    done.store(true, Ordering::Release);
    let (hist, got) = subscriber
        .join()
        .map_err(|_| "subscriber thread panicked".to_string())??;
    let us = |q: f64| hist.value_at_quantile(q) as f64 / 1_000.0;
    println!(
        "{name:>12}: n={got}/{samples} p50={:.2} µs p99={:.2} µs p99.9={:.2} µs max={:.2} µs",
        us(0.5),
        us(0.99),
        us(0.999),
        hist.max() as f64 / 1_000.0
    );
    Ok(())
}

fn main() {
    let args = match parse_args() {
        Ok(a) => a,
        Err(e) => {
            eprintln!("hop_latency: {e}");
            std::process::exit(2);
        }
    };
    println!(
        "hop_latency: {} samples, one every {} µs, publisher thread -> subscriber thread (CLOCK_MONOTONIC)",
        args.samples,
        args.interval_ns / 1_000
    );
    for (name, policy) in args.policies.clone() {
        if let Err(e) = run_one(name, policy, &args) {
            eprintln!("hop_latency [{name}]: {e}");
            std::process::exit(1);
        }
    }
}
