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
mod error;
pub mod host;
mod link;
pub mod lockstep_loop;
mod motion;
mod native;
mod options;
mod qemu_board;
mod qemu_line;
mod results;
mod setup;
pub mod world;

pub use boot::resolve_firmware;
pub use error::RunError;
pub use lockstep_loop::{BoardClock, ClockFigures, Fate};
pub use motion::{Leg, MotionFigures, StateLine};
pub use options::{Idle, Observer, RunOptions, RunProgress};

use crate::report::Report;
use crate::spec::{NodeSpec, Scenario};
use ending::Ending;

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
            if let (Some(t0), Some(p)) = (ending.ia_t0(), &world.power) {
                p.lock().unwrap_or_else(|e| e.into_inner()).set_t0(t0);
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
        match node {
            NodeSpec::Qemu { name, .. } => {
                if !host.boards.iter().any(|b| &b.name == name) {
                    return Err(RunError::NotConnected { node: name.clone() });
                }
            }
            NodeSpec::Native { name, .. } => {
                return Err(RunError::NativeOnTheBench { node: name.clone() })
            }
            NodeSpec::EmulatedIa { .. } => {}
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
