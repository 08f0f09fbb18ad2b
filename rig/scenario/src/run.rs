//! Executing a scenario: boot the QEMU boards, put them and the emulated boards on the bus
//! hub, run the plant, record everything, then check the expectations.
use std::collections::BTreeMap;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use bus_hub::{
    BusNode, Clock, Hub, HubConfig, PacedClock, ResponderNode, UnixSocketNode, WireSink,
};
use bus_protocol::instructions::MoveServos;
use bus_protocol::{Address, Frame};
use rig_qemu::{BoardConfig, Drift, Firmware, LogLine, QemuBoard, Straps, Uart};

use crate::ia::{EmulatedIa, IaRecord};
use crate::pace::Pacer;
use crate::plant::Plant;
use crate::report::{self, BusHealth, Measured, Report, ServoSample};
use crate::spec::{NodeSpec, Scenario};
use crate::trace::{self, Recorder};

/// How to run.
#[derive(Clone)]
pub struct RunOptions {
    /// Where to write the trace, logs and report (created if missing).
    pub out_dir: PathBuf,
    /// Where board images named in the spec (`mf`, `ia`, `power`) are.
    pub firmware_dir: PathBuf,
    /// Print progress to stderr.
    pub progress: bool,
    /// Pin each QEMU board to one host CPU (round robin). Guest time then lags host time
    /// less (-4.5 % instead of -8.5 % on 2 CPUs), but a rig thread that lands on a board's
    /// CPU can stall that board for 10-20 ms; the world clock absorbs the lag anyway, so the
    /// default is off.
    pub pin_cpus: bool,
    /// Set (e.g. by a Ctrl-C handler) to end the run early: everything recorded so far is
    /// still written, and the report says the run was interrupted.
    pub interrupt: Option<Arc<AtomicBool>>,
    /// Called about every 100 ms while the scenario runs (for a progress bar).
    pub observer: Option<Observer>,
}

/// A progress callback, see [`RunOptions::observer`].
pub type Observer = Arc<dyn Fn(&RunProgress) + Send + Sync>;

impl std::fmt::Debug for RunOptions {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("RunOptions")
            .field("out_dir", &self.out_dir)
            .field("firmware_dir", &self.firmware_dir)
            .field("progress", &self.progress)
            .field("pin_cpus", &self.pin_cpus)
            .field("interrupt", &self.interrupt.is_some())
            .field("observer", &self.observer.is_some())
            .finish()
    }
}

/// Where a run is, for [`RunOptions::observer`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RunProgress {
    /// `false` while the IA discovers the boards (before time zero).
    pub started: bool,
    /// Scenario time elapsed (world clock, after time zero), ms.
    pub elapsed_ms: u64,
    /// The scenario's duration, ms.
    pub duration_ms: u64,
    /// The world clock's current rate (world ns per host ns).
    pub rate: f64,
}

/// Why a run could not be carried out (assertion failures are not errors: see the report).
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum RunError {
    /// A firmware image is missing or unusable.
    #[error("node {node}: {source}")]
    Firmware {
        /// The node.
        node: String,
        /// Why.
        source: rig_qemu::FirmwareError,
    },
    /// QEMU could not start.
    #[error("node {node}: {source}")]
    Qemu {
        /// The node.
        node: String,
        /// Why.
        source: rig_qemu::QemuError,
    },
    /// A board never logged its boot line.
    #[error("node {node} did not boot within {secs} s (its log: {log})")]
    NoBoot {
        /// The node.
        node: String,
        /// Time allowed.
        secs: u64,
        /// What it logged.
        log: String,
    },
    /// A stimulus cannot be encoded.
    #[error("stimulus {index}: {message}")]
    Stimulus {
        /// Index in the spec.
        index: usize,
        /// Why.
        message: String,
    },
    /// The bus hub failed.
    #[error("bus hub: {0}")]
    Hub(String),
    /// Writing the outputs failed.
    #[error("writing {path}: {source}")]
    Output {
        /// The file.
        path: PathBuf,
        /// The error.
        source: std::io::Error,
    },
}

const BOOT_TIMEOUT: Duration = Duration::from_secs(15);
/// How long the run goes on after the IA's last exchange (or the scenario's end).
const GRACE_NS: u64 = 10_000_000;
/// How long past its end a scenario may run while a late IA catches up.
const LATE_CAP_NS: u64 = 2_000_000_000;
/// Plant step and sampling period.
const PLANT_TICK: Duration = Duration::from_millis(1);

struct QemuNode {
    name: String,
    address: u8,
    board: QemuBoard,
    logs: Vec<LogLine>,
}

fn say(opts: &RunOptions, msg: impl std::fmt::Display) {
    if opts.progress {
        eprintln!("rig run: {msg}");
    }
}

fn resolve_firmware(dir: &Path, firmware: &str) -> PathBuf {
    if firmware.contains('/') || firmware.ends_with(".elf") {
        PathBuf::from(firmware)
    } else {
        dir.join(firmware)
    }
}

/// Runs `scenario`; writes `trace.jsonl`, `frames.jsonl`, `golden.txt`, `servos.csv`,
/// `logs/<node>.log` and `report.json` into `opts.out_dir`.
pub fn run(scenario: &Scenario, opts: &RunOptions) -> Result<Report, RunError> {
    let out = |name: &str| opts.out_dir.join(name);
    std::fs::create_dir_all(out("logs")).map_err(|source| RunError::Output {
        path: out("logs"),
        source,
    })?;

    // 1. Boot the QEMU boards; each answers its straps, then logs its boot line. Optionally
    // one host CPU per board (round robin), see `BoardConfig::cpu`.
    let cpus = rig_qemu::available_cpus();
    let mut qemus = Vec::new();
    for node in &scenario.nodes {
        let NodeSpec::Qemu {
            name,
            firmware,
            address,
        } = node
        else {
            continue;
        };
        let path = resolve_firmware(&opts.firmware_dir, firmware);
        let fw = Firmware::load(&path).map_err(|source| RunError::Firmware {
            node: name.clone(),
            source,
        })?;
        let config = BoardConfig {
            straps: Straps {
                address_switches: *address,
                jumpers: 0,
            },
            cpu: (opts.pin_cpus && cpus.len() > 1).then(|| cpus[qemus.len() % cpus.len()]),
            ..BoardConfig::new(name.clone())
        };
        say(
            opts,
            format!("booting {name} ({}) at address {address}", path.display()),
        );
        let board = QemuBoard::spawn(Arc::new(fw), &config).map_err(|source| RunError::Qemu {
            node: name.clone(),
            source,
        })?;
        qemus.push(QemuNode {
            name: name.clone(),
            address: *address,
            board,
            logs: Vec::new(),
        });
    }
    for q in &mut qemus {
        let deadline = Instant::now() + BOOT_TIMEOUT;
        loop {
            match q.board.logs().recv_timeout(Duration::from_millis(50)) {
                Ok(line) => {
                    let boot = line.message.starts_with("boot ");
                    q.logs.push(line);
                    if boot {
                        break;
                    }
                }
                Err(_) if Instant::now() < deadline => {}
                Err(_) => {
                    return Err(RunError::NoBoot {
                        node: q.name.clone(),
                        secs: BOOT_TIMEOUT.as_secs(),
                        log: q
                            .logs
                            .iter()
                            .map(|l| l.message.clone())
                            .collect::<Vec<_>>()
                            .join(" | "),
                    })
                }
            }
        }
    }

    // 2. The world clock, paced to the boards (see `pace`). The plant: PWM servos fed by the
    // boards' I/O links, AX-12 buses on their aux UARTs.
    let clock = PacedClock::starting_at(Instant::now());
    let mut pacer = Pacer::new(clock.clone(), qemus.len());
    let stop = Arc::new(AtomicBool::new(false));
    let mut plant = Plant::new(&scenario.servos);
    let mut ax12_threads = Vec::new();
    for q in &mut qemus {
        if let Some(stream) = q.board.take_uart(Uart::Aux) {
            ax12_threads.push(plant.spawn_ax12_bus(q.address, stream, clock.clone(), stop.clone()));
        }
    }

    // 3. The bus: every node on the hub, in spec order (node ids index `names`).
    let schedule = stimuli(scenario, opts)?;
    let record = Arc::new(Mutex::new(IaRecord::default()));
    let mut nodes: Vec<Box<dyn BusNode>> = Vec::new();
    let mut names = Vec::new();
    let mut discovery_ns = 0;
    let has_ia = scenario
        .nodes
        .iter()
        .any(|n| matches!(n, NodeSpec::EmulatedIa { .. }));
    for node in &scenario.nodes {
        match node {
            NodeSpec::EmulatedIa {
                name,
                poll,
                poll_period_ms,
                answer_timeout_ms,
                discovery_ms,
            } => {
                discovery_ns = discovery_ns.max(discovery_ms * 1_000_000);
                let ia = EmulatedIa::new(
                    poll.clone(),
                    poll_period_ms * 1_000_000,
                    answer_timeout_ms * 1_000_000,
                    discovery_ms * 1_000_000,
                    scenario.duration_ms * 1_000_000,
                    schedule.clone(),
                    record.clone(),
                );
                nodes.push(Box::new(ResponderNode::new(name.clone(), ia)));
            }
            NodeSpec::Qemu { name, .. } => {
                let q = qemus
                    .iter_mut()
                    .find(|q| &q.name == name)
                    .expect("booted above");
                let stream = q.board.take_uart(Uart::Bus).expect("bus socket");
                let node = UnixSocketNode::new(name.clone(), stream)
                    .map_err(|e| RunError::Hub(e.to_string()))?;
                nodes.push(Box::new(node));
            }
        }
        names.push(node.name().to_string());
    }
    for q in &mut qemus {
        q.board.drain_untaken_uarts();
    }
    let recorder = Recorder::default();
    let duration_ns = scenario.duration_ms * 1_000_000;
    // The scenario's end counts from the end of discovery. The run goes on until the IA has
    // sent everything scheduled before the end and its last exchange is over (plus a grace
    // period), however late the host ran; `hub_limit_ns` caps it.
    let hub_limit_ns = discovery_ns + duration_ns + LATE_CAP_NS;
    let baud = scenario.bus.baud;
    let hub_stop = stop.clone();
    let hub_recorder = recorder.clone();
    let hub_names = names.clone();
    let scenario_name = scenario.name.clone();
    let hub_clock = clock.clone();
    let hub = std::thread::Builder::new()
        .name("bus-hub".into())
        .spawn(move || -> Result<bus_hub::HubStats, String> {
            let mut hub = Hub::with_clock(HubConfig::new(baud), Box::new(hub_clock))
                .map_err(|e| e.to_string())?;
            for node in nodes {
                hub.add_node(node);
            }
            // Publish the live bus for `rig tap`; a run works without it.
            let fabric = fabric::RunName::new(&scenario_name)
                .ok()
                .and_then(|run| fabric::Fabric::open(&run, "hub").ok());
            let announcement = fabric
                .as_ref()
                .and_then(|f| f.announce_run(&hub_names, baud).ok());
            let mut publisher = fabric
                .as_ref()
                .and_then(|f| fabric::WirePublisherSink::new(f).ok());
            let mut recorder = hub_recorder;
            let result = match publisher.as_mut() {
                Some(p) => {
                    let mut sink = (&mut recorder, p);
                    hub.run_until(
                        &hub_stop,
                        Some(hub_limit_ns),
                        &mut sink as &mut dyn WireSink,
                    )
                }
                None => hub.run_until(&hub_stop, Some(hub_limit_ns), &mut recorder),
            };
            drop(announcement);
            result.map_err(|e| e.to_string())?;
            Ok(hub.stats())
        })
        .map_err(|e| RunError::Hub(e.to_string()))?;
    say(
        opts,
        format!("running {} for {} ms", scenario.name, scenario.duration_ms),
    );

    // 4. Plant loop: PWM from the I/O links, servo models, sampling, logs.
    let mut interrupted = false;
    let mut last_progress = Instant::now();
    let mut samples: Vec<ServoSample> = Vec::new();
    let mut last: BTreeMap<u8, u16> = BTreeMap::new();
    let mut finished_at: Option<u64> = None;
    loop {
        let (t0, finished) = {
            let r = record.lock().unwrap_or_else(|e| e.into_inner());
            (r.t0_ns, r.finished)
        };
        let now = clock.now_ns();
        let end_ns = t0.unwrap_or(discovery_ns) + duration_ns;
        if finished && finished_at.is_none() {
            finished_at = Some(now);
        }
        // Without an IA nothing schedules the bus: the scenario ends on time.
        let done_at = if has_ia { finished_at } else { Some(end_ns) };
        if done_at.is_some_and(|f| now >= f.max(end_ns) + GRACE_NS) || now >= hub_limit_ns {
            break;
        }
        if opts
            .interrupt
            .as_ref()
            .is_some_and(|f| f.load(Ordering::SeqCst))
        {
            say(
                opts,
                "interrupted: stopping the boards and writing what was recorded",
            );
            interrupted = true;
            break;
        }
        let now_us = clock.now_ns() / 1000;
        for (k, q) in qemus.iter_mut().enumerate() {
            while let Ok(msg) = q.board.link_events().try_recv() {
                if let rig_qemu::FromBoard::Pwm { pulses } = msg {
                    plant.on_pwm(q.address, &pulses, now_us);
                }
            }
            while let Ok(line) = q.board.logs().try_recv() {
                if let Some(guest_us) = line.guest_us {
                    let arrived = q.board.started() + Duration::from_micros(line.host_us);
                    pacer.observe(k, guest_us, arrived);
                }
                q.logs.push(line);
            }
        }
        pacer.update(Instant::now());
        if let Some(observe) = &opts.observer {
            if last_progress.elapsed() >= Duration::from_millis(100) {
                last_progress = Instant::now();
                let now = clock.now_ns();
                observe(&RunProgress {
                    started: t0.is_some(),
                    elapsed_ms: t0.map_or(0, |t| now.saturating_sub(t) / 1_000_000),
                    duration_ms: scenario.duration_ms,
                    rate: clock.rate(),
                });
            }
        }
        plant.step(now_us);
        for (id, position) in plant.positions(now_us) {
            if last.insert(id, position) != Some(position) {
                samples.push(ServoSample {
                    t_us: now_us,
                    id,
                    position,
                });
            }
        }
        std::thread::sleep(PLANT_TICK);
    }

    // 5. Stop everything, keep every log line.
    stop.store(true, Ordering::SeqCst);
    let stats = hub
        .join()
        .map_err(|_| RunError::Hub("the hub thread panicked".into()))?
        .map_err(RunError::Hub)?;
    for t in ax12_threads {
        let _ = t.join();
    }
    for q in &mut qemus {
        q.board.stop();
        while let Ok(line) = q.board.logs().recv_timeout(Duration::from_millis(100)) {
            q.logs.push(line);
        }
    }

    // 6. Trace, latency, report.
    let char_ns = 10_000_000_000 / u64::from(baud);
    let tr = trace::decode(&recorder.events(), &names, char_ns);
    let ia = record.lock().expect("record lock").clone();
    let mut latency = BTreeMap::new();
    let mut drift_pct = BTreeMap::new();
    for q in &qemus {
        latency.insert(q.name.clone(), latency_samples(&q.logs));
        let stamped: Vec<&LogLine> = q.logs.iter().filter(|l| l.guest_us.is_some()).collect();
        if let (Some(first), Some(lastl)) = (stamped.first(), stamped.last()) {
            if let Some(d) = Drift::between(first, lastl) {
                drift_pct.insert(q.name.clone(), d.percent());
            }
        }
    }
    let mut guest_ahead_of_world_ms = BTreeMap::new();
    for (q, error) in qemus.iter().zip(pacer.errors_us()) {
        if let Some(e) = error {
            guest_ahead_of_world_ms.insert(q.name.clone(), e / 1000.0);
        }
    }
    let bus = BusHealth {
        frames: tr.frames.iter().filter(|f| !f.error).count(),
        decode_errors: tr.frames.iter().filter(|f| f.error).count(),
        collisions: stats.collisions,
        timeouts: ia.timeouts.len(),
        timeouts_by_address: ia.timeouts.iter().fold(BTreeMap::new(), |mut m, (a, _)| {
            *m.entry(*a).or_insert(0) += 1;
            m
        }),
        polls: ia.polls.len(),
        absent: ia.absent.clone(),
        discovery_ms: ia.t0_ns.map(|t| t as f64 / 1e6),
    };
    let initial: Vec<(u8, u16)> = scenario.servos.iter().map(|s| (s.id, s.initial)).collect();
    let stimuli_sent_us: Vec<u64> = ia.stimuli_sent_ns.iter().map(|t| t / 1000).collect();
    let mut report = report::check(
        scenario,
        Measured {
            samples: &samples,
            initial: &initial,
            stimuli_sent_us: &stimuli_sent_us,
            frames: &tr.frames,
            bus,
            latency,
            drift_pct,
            world_clock: pacer.summary(),
            guest_ahead_of_world_ms,
        },
    );

    if interrupted {
        report.interrupted = true;
        report.passed = false;
    }
    write_jsonl(&out("trace.jsonl"), &tr.bytes)?;
    write_jsonl(&out("frames.jsonl"), &tr.frames)?;
    write_file(&out("golden.txt"), &trace::golden(&tr.frames))?;
    let mut csv = String::from("t_us,id,position\n");
    for s in &samples {
        csv.push_str(&format!("{},{},{}\n", s.t_us, s.id, s.position));
    }
    write_file(&out("servos.csv"), &csv)?;
    for q in &qemus {
        let text: String = q.logs.iter().map(|l| format!("{l}\n")).collect();
        write_file(&out(&format!("logs/{}.log", q.name)), &text)?;
    }
    let json = serde_json::to_string_pretty(&report).expect("report serialises");
    write_file(&out("report.json"), &json)?;
    Ok(report)
}

/// The scenario's stimuli as bytes from the IA, at their times (ns after discovery).
fn stimuli(scenario: &Scenario, _opts: &RunOptions) -> Result<Vec<(u64, Vec<u8>)>, RunError> {
    let mut out = Vec::new();
    for (index, stim) in scenario.stimuli.iter().enumerate() {
        if let Some(raw) = stim.raw_bytes() {
            let bytes = raw.map_err(|message| RunError::Stimulus { index, message })?;
            out.push((stim.at_ms * 1_000_000, bytes));
            continue;
        }
        let Some(mv) = &stim.move_servos else {
            continue;
        };
        let entries: Vec<(u8, u16, u16)> =
            mv.servos.iter().map(|e| (e[0] as u8, e[1], e[2])).collect();
        let msg = MoveServos::new(mv.time_ms, &entries).map_err(|e| RunError::Stimulus {
            index,
            message: e.to_string(),
        })?;
        let frame = Frame::new(Address::IA, Address::BROADCAST, msg);
        let bytes = frame.to_bytes().map_err(|e| RunError::Stimulus {
            index,
            message: e.to_string(),
        })?;
        out.push((stim.at_ms * 1_000_000, bytes.to_vec()));
    }
    Ok(out)
}

/// Answer latencies (µs, guest clock) from a board's `latency q_end=<µs> a_start=<µs>` lines.
pub fn latency_samples(logs: &[LogLine]) -> Vec<f64> {
    logs.iter()
        .filter_map(|l| {
            let rest = l.message.strip_prefix("latency ")?;
            let mut q_end = None;
            let mut a_start = None;
            for field in rest.split_whitespace() {
                if let Some(v) = field.strip_prefix("q_end=") {
                    q_end = v.parse::<u64>().ok();
                } else if let Some(v) = field.strip_prefix("a_start=") {
                    a_start = v.parse::<u64>().ok();
                }
            }
            Some(a_start?.checked_sub(q_end?)? as f64)
        })
        .collect()
}

fn write_file(path: &Path, text: &str) -> Result<(), RunError> {
    std::fs::write(path, text).map_err(|source| RunError::Output {
        path: path.to_path_buf(),
        source,
    })
}

fn write_jsonl<T: serde::Serialize>(path: &Path, rows: &[T]) -> Result<(), RunError> {
    let err = |source| RunError::Output {
        path: path.to_path_buf(),
        source,
    };
    let mut f = std::io::BufWriter::new(std::fs::File::create(path).map_err(err)?);
    for row in rows {
        serde_json::to_writer(&mut f, row).map_err(|e| err(e.into()))?;
        f.write_all(b"\n").map_err(err)?;
    }
    f.flush().map_err(err)
}
