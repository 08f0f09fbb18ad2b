//! The host-time backend: boards the rig cannot stop, on the bench behind serial adapters (or
//! QEMU boards behind pseudo-terminals, which look the same), run on their own clocks; the
//! world follows the host clock, waking when a port is readable or its next deadline comes.
//!
//! The caller connects the boards ([`HostBoards`]: one bus node per adapter, the AX-12 buses
//! the rig serves) and [`super::run_on_host`] runs the scenario around them. Every figure of
//! such a run is on the host clock, and the report says so.
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use bus_hub::{BusNode, Clock, HubConfig, MonotonicClock, Waiter};
use io_link::FromBoard;
use rig_qemu::{LogLine, QemuBoard};

use super::error::RunError;
use super::lockstep_loop::{ClockFigures, End, Fate};
use super::world::World;

/// Boards connected by the caller, for [`super::run_on_host`]. The run's clock starts with
/// the run, however long connecting took: its nodes get it then
/// ([`BusNode::start_clock`]).
#[derive(Default)]
pub struct HostBoards {
    /// The bus: one node per serial port (boards sharing an adapter share its node).
    pub bus: Vec<Box<dyn BusNode>>,
    /// The AX-12 buses the rig serves with the spec's servo models: (spec node, its port).
    pub ax12: Vec<(String, Box<dyn BusNode>)>,
    /// Every spec node the caller connected, in spec order.
    pub boards: Vec<HostBoard>,
}

/// A real board's log, read while the run goes: on the bench, defmt over RTT through its debug
/// probe (`rig_bench::rtt_log`). The host loop polls it on every turn: it must not block.
pub trait BoardLog: Send {
    /// The lines that arrived since the last call. Where the log stopped early (the probe
    /// went away), a [`rig_qemu::LineSource::Rig`] line says so; the lines before it are kept.
    fn poll(&mut self) -> Vec<LogLine>;
    /// Stops reading after a last read, and returns what had not been polled yet.
    fn finish(&mut self) -> Vec<LogLine>;
}

/// One board on host time.
pub struct HostBoard {
    /// The spec node it plays.
    pub name: String,
    /// Its bus address.
    pub address: u8,
    /// A QEMU board standing in for hardware: the rig reads its log and its PWM outputs (a
    /// real board's are its own), and stops it at the end.
    pub qemu: Option<QemuBoard>,
    /// A real board's log, when the rig can read it (a flashed board's RTT).
    pub log: Option<Box<dyn BoardLog>>,
    /// Log lines read so far.
    pub logs: Vec<LogLine>,
    /// Set when it left the run early.
    pub fate: Option<Fate>,
}

impl HostBoard {
    /// A board the rig only sees on its ports.
    pub fn hardware(name: impl Into<String>, address: u8) -> Self {
        HostBoard {
            name: name.into(),
            address,
            qemu: None,
            log: None,
            logs: Vec::new(),
            fate: None,
        }
    }
}

/// How the host loop runs.
pub struct HostCoordination<'a> {
    /// The run's time zero.
    pub clock: MonotonicClock,
    /// Ctrl-C.
    pub interrupt: Option<&'a AtomicBool>,
    /// Called about every 100 ms of wall time with the run time.
    pub progress: &'a mut dyn FnMut(u64),
}

/// Longest sleep between two looks at the boards and the stop flag.
const IDLE_WAIT: Duration = Duration::from_millis(2);

/// Runs the world on host time until `done(world)` holds or the run is interrupted.
pub fn run(
    boards: &mut [HostBoard],
    world: &mut World,
    c: HostCoordination<'_>,
    mut done: impl FnMut(&World) -> bool,
) -> Result<(End, ClockFigures), RunError> {
    let hub_error = |e: bus_hub::HubError| RunError::Hub(e.to_string());
    let started = Instant::now();
    let mut fig = ClockFigures {
        resolution_ns: Some(1),
        ..ClockFigures::on(run_format::Clock::Host)
    };
    let mut waiter = Waiter::new().map_err(hub_error)?;
    let mut watched: Vec<std::os::fd::RawFd> = Vec::new();
    let mut watched_at: Option<usize> = None;
    // No spinning before deadlines: the boards (QEMU stand-ins among them) need the CPUs more
    // than the rig needs µs-exact wake-ups, and what the rig stamps on the host clock is
    // late by the adapters' delay anyway.
    let cfg = HubConfig {
        idle_wait_ns: IDLE_WAIT.as_nanos() as u64,
        spin_ns: 0,
        ..HubConfig::new(1_000_000)
    };
    let mut last_progress = Instant::now();
    let mut last_now = 0u64;
    let end = loop {
        let now = c.clock.now_ns();
        fig.longest_step_ns = fig.longest_step_ns.max(now.saturating_sub(last_now));
        last_now = now;
        // Through every deadline that fell due since the last turn, in time order, as in
        // the lockstep: a late turn stamps what a port handed over meanwhile at the first of
        // them, but never lets a receiver see a silence that was not on its wire.
        world.advance_to(now);
        fig.barriers += 1;
        for b in boards.iter_mut() {
            watch_qemu(b, world, now);
            if let Some(log) = b.log.as_mut() {
                b.logs.extend(log.poll());
            }
        }
        if done(world) {
            break End::Done;
        }
        if c.interrupt.is_some_and(|f| f.load(Ordering::Relaxed)) {
            break End::Interrupted;
        }
        if last_progress.elapsed() >= Duration::from_millis(100) {
            last_progress = Instant::now();
            (c.progress)(now);
        }
        // Watch the ports of the nodes still connected: the set changes only when a node
        // leaves a line.
        let departures: usize = world.wires.iter().map(|w| w.node_events.len()).sum();
        if Some(departures) != watched_at {
            watched_at = Some(departures);
            let fds: Vec<_> = world.wires.iter().flat_map(|w| w.hub.node_fds()).collect();
            resync(&mut waiter, &mut watched, &fds)?;
        }
        let next = world.next_deadline();
        waiter
            .wait_real(&c.clock, Some(next.max(now)), &cfg)
            .map_err(hub_error)?;
    };
    fig.finish(c.clock.now_ns(), started.elapsed());
    Ok((end, fig))
}

/// Makes `waiter` watch exactly `fds`.
fn resync(
    waiter: &mut Waiter,
    watched: &mut Vec<std::os::fd::RawFd>,
    fds: &[std::os::fd::RawFd],
) -> Result<(), RunError> {
    for fd in watched.clone() {
        if !fds.contains(&fd) {
            waiter.deregister(fd);
            watched.retain(|&f| f != fd);
        }
    }
    for &fd in fds {
        if !watched.contains(&fd) {
            waiter
                .register(fd, fd as u64)
                .map_err(|e| RunError::Hub(e.to_string()))?;
            watched.push(fd);
        }
    }
    Ok(())
}

/// Boards whose port left a line (unplugged, a stand-in's QEMU gone) and that have no fate
/// yet get [`Fate::Disconnected`], with the first line they left. A node named `mf1+mf3` (one
/// adapter) carries both boards.
pub(super) fn note_departures(boards: &mut [HostBoard], world: &World) {
    for wire in &world.wires {
        for ev in &wire.node_events {
            let bus_hub::NodeEventKind::Disconnected { reason } = &ev.kind;
            let Some(node) = wire.names.get(ev.node.0 as usize) else {
                continue;
            };
            for b in boards.iter_mut().filter(|b| b.fate.is_none()) {
                if node.split('+').any(|n| n == b.name) {
                    b.fate = Some(Fate::Disconnected {
                        at_ns: ev.at_ns,
                        line: wire.name.clone(),
                        reason: reason.clone(),
                    });
                }
            }
        }
    }
}

/// A QEMU stand-in: its PWM outputs go to the plant (a real board's drive real servos), its
/// log is kept, its exit noted.
fn watch_qemu(b: &mut HostBoard, world: &World, now_ns: u64) {
    let Some(qemu) = b.qemu.as_mut() else { return };
    while let Ok(msg) = qemu.link_events().try_recv() {
        if let FromBoard::Pwm { pulses } = msg {
            world
                .plant
                .lock()
                .unwrap_or_else(|e| e.into_inner())
                .on_pwm(b.address, &pulses, now_ns / 1000);
        }
    }
    while let Ok(line) = qemu.logs().try_recv() {
        b.logs.push(line);
    }
    if b.fate.is_none() {
        if let Some(exit) = qemu.try_exit() {
            b.fate = Some(Fate::Died {
                at_ns: now_ns,
                status: format!("{exit:?}"),
            });
            tracing::warn!(board = %b.name, "QEMU exited during the run");
        }
    }
}

impl std::fmt::Debug for HostBoards {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("HostBoards")
            .field(
                "bus",
                &self
                    .bus
                    .iter()
                    .map(|n| n.name().to_string())
                    .collect::<Vec<_>>(),
            )
            .field(
                "ax12",
                &self.ax12.iter().map(|(b, _)| b.clone()).collect::<Vec<_>>(),
            )
            .field(
                "boards",
                &self
                    .boards
                    .iter()
                    .map(|b| b.name.clone())
                    .collect::<Vec<_>>(),
            )
            .finish()
    }
}
