//! Executing a scenario, phase by phase (as RTIC's `xtask/src/run/`):
//! - [`boot`]: start each board of the lockstep ([`board::Board`]; a QEMU guest under the
//!   lockstep plugin, [`qemu_board`]), parked at time 0;
//! - [`setup`](self::setup): the world around them: the bus, each board's AX-12 bus and I/O
//!   link (each a bus hub), the emulated IA, the plant, all on one virtual clock;
//! - [`lockstep_loop`]: boards and world advance together until the scenario is over;
//! - [`results`]: trace, latency on the wire, report, files.
//!
//! Wall time changes no result: a loaded host only makes a run slower.
//!
//! On the bench ([`run_on_host`]) the boards' clocks cannot be stopped: the caller connects
//! them ([`host::HostBoards`]), the same world is built around them on the host clock, and
//! [`host`]'s loop replaces the lockstep one. The results phase is the same.
pub mod board;
mod boot;
mod ending;
pub mod host;
mod link;
pub mod lockstep_loop;
mod motion;
mod qemu_board;
mod qemu_line;
mod results;
mod setup;
pub mod world;

use std::path::PathBuf;
use std::sync::atomic::AtomicBool;
use std::sync::Arc;
use std::time::Duration;

pub use boot::resolve_firmware;
pub use lockstep_loop::{BoardClock, ClockFigures, Fate};
pub use motion::{Leg, MotionFigures, StateLine};

use crate::report::Report;
use crate::spec::{NodeSpec, Scenario};
use ending::Ending;

/// How to run.
#[derive(Clone)]
pub struct RunOptions {
    /// Where to write the trace, logs and report (created if missing).
    pub out_dir: PathBuf,
    /// Where board images named in the spec (`mf`, `ia`, `power`) are.
    pub firmware_dir: PathBuf,
    /// Print progress to stderr.
    pub progress: bool,
    /// Set (e.g. by a Ctrl-C handler) to end the run early: everything recorded so far is
    /// still written, and the report says the run was interrupted.
    pub interrupt: Option<Arc<AtomicBool>>,
    /// Called about every 100 ms of wall time while the scenario runs (for a progress bar).
    pub observer: Option<Observer>,
    /// A QEMU board that does not reach the barrier for this long (wall time) is reported
    /// stuck and stopped; the run goes on without it.
    pub stuck_after: Duration,
    /// Longest step between two barriers (ns of virtual time). The default, one character at
    /// the fastest line's baud rate, delivers every byte exactly; a longer one runs faster
    /// and delivers up to one quantum late (the report gives the worst error).
    pub quantum_ns: Option<u64>,
    /// Take longer steps where the protocol says nothing unknown can reach a board: while
    /// no question is out on the bus (only the IA speaks unasked), within an AX-12 bus's
    /// reply delay, on an I/O link after its straps. Deliveries stay exact (the report's
    /// worst delivery error says so); off, every step is one quantum.
    pub protocol_lookahead: bool,
    /// Play these recorded frames instead of the emulated IA (`rig replay`): the spec's
    /// emulated IA node sends them at their times and the run ends after the last.
    pub replay: Option<Arc<crate::replay::Script>>,
}

impl RunOptions {
    /// Defaults: no progress, no interrupt flag, stuck after 10 s, exact quantum.
    pub fn new(out_dir: impl Into<PathBuf>, firmware_dir: impl Into<PathBuf>) -> Self {
        RunOptions {
            out_dir: out_dir.into(),
            firmware_dir: firmware_dir.into(),
            progress: false,
            interrupt: None,
            observer: None,
            stuck_after: Duration::from_secs(10),
            quantum_ns: None,
            protocol_lookahead: true,
            replay: None,
        }
    }
}

/// A progress callback, see [`RunOptions::observer`].
pub type Observer = Arc<dyn Fn(&RunProgress) + Send + Sync>;

impl std::fmt::Debug for RunOptions {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("RunOptions")
            .field("out_dir", &self.out_dir)
            .field("firmware_dir", &self.firmware_dir)
            .field("progress", &self.progress)
            .field("interrupt", &self.interrupt.is_some())
            .field("observer", &self.observer.is_some())
            .field("stuck_after", &self.stuck_after)
            .field("quantum_ns", &self.quantum_ns)
            .field("protocol_lookahead", &self.protocol_lookahead)
            .field("replay", &self.replay.as_ref().map(|s| s.frames.len()))
            .finish()
    }
}

/// Where a run is, for [`RunOptions::observer`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RunProgress {
    /// `false` while the emulated IA discovers the boards (before time zero; without an
    /// emulated IA time zero is the boot).
    pub started: bool,
    /// Scenario time elapsed (virtual, after time zero), ms.
    pub elapsed_ms: u64,
    /// The scenario's duration, ms.
    pub duration_ms: u64,
    /// Virtual time per wall time so far.
    pub real_time_factor: f64,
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
    /// QEMU did not reach its first barrier.
    #[error("node {node}: QEMU did not reach the lockstep barrier within {secs} s (is the plugin loaded? QEMU said: {log})")]
    NoBarrier {
        /// The node.
        node: String,
        /// Time allowed.
        secs: u64,
        /// What QEMU printed.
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
    /// A spec node has no board on the bench.
    #[error("node {node} is not connected: map it to a board in the bench file (`[board.{node}]` with a `port`, or `qemu = true` to rehearse with QEMU)")]
    NotConnected {
        /// The node.
        node: String,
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

/// Creates the run directory (and its `logs/`).
fn make_out_dir(opts: &RunOptions) -> Result<(), RunError> {
    let logs = opts.out_dir.join("logs");
    std::fs::create_dir_all(&logs).map_err(|source| RunError::Output { path: logs, source })
}

/// Runs `scenario`; writes `trace.jsonl`, `frames.jsonl`, `golden.txt`, `servos.csv`,
/// `logs/<node>.log` and `report.json` into `opts.out_dir`.
pub fn run(scenario: &Scenario, opts: &RunOptions) -> Result<Report, RunError> {
    make_out_dir(opts)?;
    let mut boards = boot::boot(scenario, opts)?;
    let mut setup = setup::setup(scenario, opts, setup::Boards::Lockstep(&boards))?;
    let quantum_ns = opts.quantum_ns.unwrap_or(setup.char_ns_min).max(1);
    let started = std::time::Instant::now();
    let watch = Ending::new(scenario, &setup);
    let mut progress = |t_ns: u64| watch.progress(opts, started, t_ns);
    let mut ending = Ending::new(scenario, &setup);
    let (end, clock) = lockstep_loop::run(
        &mut boards,
        &mut setup.world,
        lockstep_loop::Coordination {
            quantum_ns,
            protocol_lookahead: opts.protocol_lookahead,
            stuck_after: opts.stuck_after,
            interrupt: opts.interrupt.as_deref(),
            progress: &mut progress,
        },
        |world| {
            // The chassis's figures count from the scenario's time zero.
            if let (Some(t0), Some(c)) = (ending.ia_t0(), &world.chassis) {
                c.lock()
                    .unwrap_or_else(|e| e.into_inner())
                    .set_t0(t0 / 1000);
            }
            ending.done(world.now_ns())
        },
    );
    let boards = boards
        .into_iter()
        .map(|s| results::Finished {
            name: s.board.name().to_string(),
            address: s.board.address(),
            fate: s.fate,
            logs: s.board.finish(),
        })
        .collect();
    results::finish(
        scenario,
        opts,
        boards,
        setup,
        clock,
        end == lockstep_loop::End::Interrupted,
    )
}

/// Runs `scenario` around boards the caller connected (a bench: see [`host`]), on the host
/// clock; writes the same run directory as [`run`]. Every QEMU node of the spec must be among
/// `host.boards`.
pub fn run_on_host(
    scenario: &Scenario,
    opts: &RunOptions,
    mut host: host::HostBoards,
) -> Result<Report, RunError> {
    make_out_dir(opts)?;
    for node in &scenario.nodes {
        if let NodeSpec::Qemu { name, .. } = node {
            if !host.boards.iter().any(|b| &b.name == name) {
                return Err(RunError::NotConnected { node: name.clone() });
            }
        }
    }
    let mut boards = std::mem::take(&mut host.boards);
    // The run's time zero is now, not when the boards were connected (booting them, flashing
    // them took a while): a node that stamps its reads gets this clock (the world's first
    // turn would otherwise jump over the connecting time, and the first answer would look
    // that much late).
    let clock = bus_hub::MonotonicClock::new();
    for node in host
        .bus
        .iter_mut()
        .chain(host.ax12.iter_mut().map(|(_, n)| n))
    {
        node.start_clock(clock);
    }
    let mut setup = setup::setup(scenario, opts, setup::Boards::Host(&mut host))?;
    let started = std::time::Instant::now();
    let watch = Ending::new(scenario, &setup);
    let mut progress = |t_ns: u64| watch.progress(opts, started, t_ns);
    let mut ending = Ending::new(scenario, &setup);
    let (end, clock) = host::run(
        &mut boards,
        &mut setup.world,
        host::HostCoordination {
            clock,
            interrupt: opts.interrupt.as_deref(),
            progress: &mut progress,
        },
        |world| ending.done(world.now_ns()),
    )?;
    host::note_departures(&mut boards, &setup.world);
    let boards = boards
        .into_iter()
        .map(|b| match b.qemu {
            Some(mut qemu) => results::Finished {
                logs: Some(results::stop_qemu(&mut qemu, b.logs)),
                name: b.name,
                address: b.address,
                fate: b.fate,
            },
            None => results::Finished {
                logs: b.log.map(|mut log| {
                    let mut logs = b.logs;
                    logs.extend(log.finish());
                    logs
                }),
                name: b.name,
                address: b.address,
                fate: b.fate,
            },
        })
        .collect();
    results::finish(
        scenario,
        opts,
        boards,
        setup,
        clock,
        end == lockstep_loop::End::Interrupted,
    )
}
