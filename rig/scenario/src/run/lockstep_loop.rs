//! The coordinator: the boards ([`super::board::Board`]: QEMU guests today) and the world
//! advance together on the one virtual clock.
//!
//! Each turn, with every board parked at or past time T:
//! 1. the bytes each board transmitted (stamped by its plugin) go to its lines' queues;
//! 2. the world advances to T, putting those bytes on their wires at their own times and
//!    delivering what is due (a character reaches its receivers at the end of its stop bit);
//! 3. what was delivered to a board is injected into its UART while it is parked;
//! 4. every board is granted the next horizon: the next event of the world, or T + one
//!    quantum. The quantum is at most one character time of the fastest line, so a byte a
//!    board sends during a turn cannot be due anywhere before the turn ends: nothing is ever
//!    delivered late by more than a block of guest instructions. When every board can say
//!    when it next acts on its own (native boards: `Board::next_event_ns`), the horizon is the
//!    next event of the world or of a board, however far: the run goes from event to event.
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use rig_qemu::LogLine;

use super::board::Seat;
use super::world::World;

pub use run_format::report::{BoardClock, ClockFigures, Fate};
use run_format::Clock;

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

/// Runs boards and world until `done(world)` holds or the run is interrupted.
pub fn run(
    seats: &mut [Seat],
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
    let mut t = 0u64;
    let mut last_progress = Instant::now();
    let end = loop {
        // Every live board is parked at or past `t`.
        for s in seats.iter_mut().filter(|s| s.live()) {
            s.board.collect_tx();
        }
        world.advance_to(t);
        for s in seats.iter_mut().filter(|s| s.live()) {
            s.board.deliver(&mut fig);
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
        // When every board says when it acts next (native boards), step from event to event:
        // the world's (a byte's end, a push, a sample) or a board's.
        let boards_next = seats
            .iter()
            .filter(|s| s.live())
            .try_fold(u64::MAX, |m, s| s.board.next_event_ns().map(|e| m.min(e)));
        let step = match boards_next {
            Some(_) => u64::MAX,
            None if c.protocol_lookahead => world.lookahead_ns().max(c.quantum_ns),
            None => c.quantum_ns,
        };
        let next = world
            .next_deadline()
            .min(boards_next.unwrap_or(u64::MAX))
            .max(t + 1)
            .min(t.saturating_add(step));
        fig.longest_step_ns = fig.longest_step_ns.max(next - t);
        for s in seats.iter_mut().filter(|s| s.live()) {
            s.board.grant(next);
        }
        for s in seats.iter_mut().filter(|s| s.live()) {
            if let Err(fate) = s.board.wait(c.stuck_after) {
                tracing::warn!(board = %s.board.name(), ?fate, "board left the run");
                s.leave(fate);
            }
        }
        t = next;
        fig.barriers += 1;
    };
    for s in seats.iter_mut() {
        s.board.count(&mut fig);
    }
    fig.finish(t, started.elapsed());
    (end, fig)
}

#[cfg(test)]
mod tests;
