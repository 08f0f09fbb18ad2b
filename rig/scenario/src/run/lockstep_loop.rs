//! The coordinator: QEMU boards and the world advance together on the one virtual clock.
//!
//! Each turn, with every board parked at or past time T:
//! 1. the bytes each board transmitted (stamped by its plugin) go to its lines' queues;
//! 2. the world advances to T, putting those bytes on their wires at their own times and
//!    delivering what is due (a character reaches its receivers at the end of its stop bit);
//! 3. what was delivered to a board is injected into its UART while it is parked;
//! 4. every board is granted the next horizon: the next event of the world, or T + one
//!    quantum. The quantum is at most one character time of the fastest line, so a byte a
//!    board sends during a turn cannot be due anywhere before the turn ends: nothing is ever
//!    delivered late by more than a block of guest instructions.
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use lockstep::TxEntry;
use rig_qemu::{LockstepIo, LogLine, QemuBoard};

use super::qemu_line::{lock, Queue};
use super::world::World;

/// How a board's run ended, when it did not end with the run.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
#[serde(tag = "kind", rename_all = "kebab-case")]
pub enum Fate {
    /// QEMU exited (killed, crashed, or the firmware exited).
    Died {
        /// Virtual time of its last barrier, ms.
        at_ms: f64,
        /// Its exit status.
        status: String,
    },
    /// Its port went away (a bench board unplugged, its adapter gone): the hub noticed at
    /// `at_ms` (host clock).
    Disconnected {
        /// Run time, ms.
        at_ms: f64,
        /// The line (`bus`, `ax12:<board>`).
        line: String,
        /// What the port said.
        reason: String,
    },
    /// It stopped reaching the barrier (hung guest or host stall) for `waited_s` of wall time.
    Stuck {
        /// Virtual time of its last barrier, ms.
        at_ms: f64,
        /// Wall time waited, s.
        waited_s: f64,
    },
}

/// One QEMU board in the lockstep.
pub struct Board {
    /// Node name.
    pub name: String,
    /// Bus address.
    pub address: u8,
    /// The QEMU instance.
    pub qemu: QemuBoard,
    /// Barrier and UART sockets.
    pub io: LockstepIo,
    /// The queues of its bus, AX-12 and link UARTs (indexed by UART).
    pub lines: [Queue; 3],
    /// Its decoded log.
    pub logs: Vec<LogLine>,
    /// Set when it left the run early.
    pub fate: Option<Fate>,
}

/// Figures of the coordination, for the report.
#[derive(Debug, Clone, Default, serde::Serialize)]
pub struct ClockFigures {
    /// Always `virtual`.
    pub clock: &'static str,
    /// Guest time per instruction: the resolution of every byte's timestamp, ns.
    pub resolution_ns: u64,
    /// The exact step between two barriers (one character of the fastest line), ns.
    pub quantum_ns: u64,
    /// The longest step taken, ns (longer than the quantum where the lookahead allowed).
    pub longest_step_ns: u64,
    /// Barriers crossed.
    pub barriers: u64,
    /// Bytes injected into QEMU UARTs.
    pub injected_bytes: u64,
    /// Worst lateness of an injected byte: the board's time when it got the byte minus the
    /// byte's wire end time, ns.
    pub delivery_error_max_ns: u64,
    /// Virtual time covered, s.
    pub virtual_s: f64,
    /// Wall time taken, s.
    pub wall_s: f64,
    /// virtual_s / wall_s.
    pub real_time_factor: f64,
    /// Barrier waits in which a board had to yield the CPU.
    pub yields: u64,
    /// Barrier waits in which a board slept (futex) while others ran a long step.
    pub sleeps: u64,
    /// `wfi` instructions executed by the boards (each lets QEMU's clock jump ahead of the
    /// instruction clock; the QEMU board layer idles without it).
    pub wfi: u64,
    /// Bytes dropped on a full transmit ring (never expected).
    pub tx_dropped: u64,
    /// Bytes lost because a board's UART receive FIFO was full (it does not read that UART:
    /// the power image does not listen to the bus yet).
    pub rx_overruns: u64,
    /// On the host clock: each board's own clock (its log's timestamps) against the host's
    /// (when the rig read the lines), for the boards whose log it reads.
    #[serde(skip_serializing_if = "std::collections::BTreeMap::is_empty")]
    pub board_clocks: std::collections::BTreeMap<String, BoardClock>,
}

/// A board's own clock measured against the host's over a run: between its first and last
/// timestamped log lines, the time its timestamps advanced and the host time between reading
/// them (a few ms of reading delay at each end).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct BoardClock {
    /// The board's time between the two lines, s.
    pub board_s: f64,
    /// The host's time between reading them, s.
    pub host_s: f64,
    /// (board − host) / host, percent: negative when the board's clock runs slow.
    pub drift_pct: f64,
}

impl BoardClock {
    /// From a board's log, if it has two timestamped firmware lines far enough apart (1 s).
    pub fn of(logs: &[LogLine]) -> Option<Self> {
        let mut stamped = logs
            .iter()
            .filter(|l| l.source == rig_qemu::LineSource::Firmware && l.guest_us.is_some());
        let first = stamped.next()?;
        let drift = rig_qemu::Drift::between(first, stamped.next_back()?)?;
        (drift.host_us >= 1_000_000).then(|| BoardClock {
            board_s: drift.guest_us as f64 / 1e6,
            host_s: drift.host_us as f64 / 1e6,
            drift_pct: drift.percent(),
        })
    }
}

impl ClockFigures {
    /// Sets the time covered (`run_ns` of the run's clock) and the wall time since `started`.
    pub(super) fn finish(&mut self, run_ns: u64, started: Instant) {
        self.virtual_s = run_ns as f64 / 1e9;
        self.wall_s = started.elapsed().as_secs_f64();
        self.real_time_factor = if self.wall_s > 0.0 {
            self.virtual_s / self.wall_s
        } else {
            0.0
        };
    }
}

/// Why the loop stopped.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum End {
    /// `done` said so.
    Done,
    /// The interrupt flag was set.
    Interrupted,
}

/// How the coordinator runs.
pub struct Coordination<'a> {
    /// The exact step, ns.
    pub quantum_ns: u64,
    /// Step further when the world's lookahead allows (see `RunOptions::protocol_lookahead`).
    pub protocol_lookahead: bool,
    /// A board that does not reach the barrier for this long is stuck.
    pub stuck_after: Duration,
    /// Ctrl-C.
    pub interrupt: Option<&'a AtomicBool>,
    /// Called about every 100 ms of wall time with the virtual time.
    pub progress: &'a mut dyn FnMut(u64),
}

fn tell_gone(board: &mut Board, why: String) {
    for q in &board.lines {
        lock(q).gone = Some(why.clone());
    }
}

/// Runs boards and world until `done(world)` holds or the run is interrupted.
pub fn run(
    boards: &mut [Board],
    world: &mut World,
    c: Coordination<'_>,
    mut done: impl FnMut(&World) -> bool,
) -> (End, ClockFigures) {
    let started = Instant::now();
    let mut fig = ClockFigures {
        clock: "virtual",
        resolution_ns: lockstep::NS_PER_INSN,
        quantum_ns: c.quantum_ns,
        ..ClockFigures::default()
    };
    let mut tx: Vec<TxEntry> = Vec::new();
    let mut syncs = vec![0u32; boards.len()];
    let mut t = 0u64;
    let mut turn = 0u64;
    let mut last_progress = Instant::now();
    let end = loop {
        // Every live board is parked at or past `t`.
        for b in boards.iter_mut().filter(|b| b.fate.is_none()) {
            tx.clear();
            b.io.drain_tx(&mut tx);
            for e in &tx {
                lock(&b.lines[e.uart as usize % 3])
                    .tx
                    .push_back((e.t_ns, e.byte as u8));
            }
        }
        world.advance_to(t);
        for (k, b) in boards.iter_mut().enumerate() {
            if b.fate.is_some() {
                continue;
            }
            let now = b.io.port.now_ns();
            let mut failed = None;
            for uart in 0..3 {
                let rx = std::mem::take(&mut lock(&b.lines[uart]).rx);
                if rx.is_empty() {
                    continue;
                }
                let bytes: Vec<u8> = rx.iter().map(|&(byte, _)| byte).collect();
                for &(_, end_ns) in &rx {
                    fig.delivery_error_max_ns =
                        fig.delivery_error_max_ns.max(now.saturating_sub(end_ns));
                }
                fig.injected_bytes += bytes.len() as u64;
                if let Err(e) = b.io.inject(uart, &bytes) {
                    failed = Some(e.to_string());
                }
            }
            if let Err(e) = b.io.flush() {
                failed = Some(e.to_string());
            }
            match b.io.settle() {
                Ok(mask) => syncs[k] = mask,
                Err(e) => failed = failed.or(Some(e.to_string())),
            }
            if turn.is_multiple_of(128) {
                if let Err(e) = b.io.drain_sockets() {
                    failed = failed.or(Some(e.to_string()));
                }
            }
            if let Some(why) = failed {
                // The socket failed: QEMU is going. Let the barrier wait below tell why.
                tracing::debug!(board = %b.name, "UART I/O failed: {why}");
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
            (c.progress)(t);
        }
        let step = if c.protocol_lookahead {
            world.lookahead_ns().max(c.quantum_ns)
        } else {
            c.quantum_ns
        };
        let next = world.next_deadline().max(t + 1).min(t.saturating_add(step));
        fig.longest_step_ns = fig.longest_step_ns.max(next - t);
        for (k, b) in boards.iter_mut().enumerate() {
            if b.fate.is_none() {
                b.io.port.grant(next, std::mem::take(&mut syncs[k]));
            }
        }
        for b in boards.iter_mut() {
            if b.fate.is_some() {
                continue;
            }
            let Board { qemu, io, .. } = b;
            let mut exit = None;
            let waited = io.port.wait_parked(|elapsed| {
                exit = qemu.try_exit();
                exit.is_none() && elapsed < c.stuck_after
            });
            if let Err(waited) = waited {
                let at_ms = io.port.now_ns() as f64 / 1e6;
                let fate = match exit {
                    Some(status) => Fate::Died {
                        at_ms,
                        status: format!("{status:?}"),
                    },
                    None => {
                        qemu.stop();
                        Fate::Stuck {
                            at_ms,
                            waited_s: waited.as_secs_f64(),
                        }
                    }
                };
                tracing::warn!(board = %b.name, ?fate, "board left the run");
                tell_gone(b, format!("{fate:?}"));
                b.fate = Some(fate);
            }
        }
        t = next;
        turn += 1;
        fig.barriers += 1;
    };
    for b in boards.iter_mut() {
        fig.rx_overruns += b.io.overruns().iter().sum::<u64>();
        let (dropped, wfi, yields, sleeps) = b.io.port.counters();
        fig.tx_dropped += dropped;
        fig.wfi += wfi;
        fig.yields += yields;
        fig.sleeps += sleeps;
        let _ = b.io.drain_sockets();
    }
    fig.finish(t, started);
    (end, fig)
}
