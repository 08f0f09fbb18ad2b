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

pub use run_format::report::{BoardClock, ClockFigures, Fate};
use run_format::Clock;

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

/// A board's own clock against the host's, from its log, if it has two timestamped firmware
/// lines far enough apart (1 s).
pub fn board_clock(logs: &[LogLine]) -> Option<BoardClock> {
    {
        let mut stamped = logs
            .iter()
            .filter(|l| l.source == rig_qemu::LineSource::Firmware && l.guest_us.is_some());
        let first = stamped.next()?;
        let drift = rig_qemu::Drift::between(first, stamped.next_back()?)?;
        (drift.host_us >= 1_000_000).then(|| BoardClock {
            board_ns: drift.guest_us * 1000,
            host_ns: drift.host_us * 1000,
            drift_pct: drift.percent(),
        })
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
        resolution_ns: Some(lockstep::NS_PER_INSN),
        quantum_ns: Some(c.quantum_ns),
        delivery_error_max_ns: Some(0),
        ..ClockFigures::on(Clock::Virtual)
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
                    fig.delivery_error_max_ns = fig
                        .delivery_error_max_ns
                        .max(Some(now.saturating_sub(end_ns)));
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
                let at_ns = io.port.now_ns();
                let fate = match exit {
                    Some(status) => Fate::Died {
                        at_ns,
                        status: format!("{status:?}"),
                    },
                    None => {
                        qemu.stop();
                        Fate::Stuck {
                            at_ns,
                            waited_ns: waited.as_nanos() as u64,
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
    fig.finish(t, started.elapsed());
    (end, fig)
}
