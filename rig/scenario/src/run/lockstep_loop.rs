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
use super::qemu_line::lock;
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
    let mut granted = Vec::with_capacity(seats.len());
    let mut last_progress = Instant::now();
    let rig_cpu0 = self_cpu_ns();
    let boards_cpu0: Vec<Option<u64>> = seats.iter().map(|s| s.board.cpu_ns()).collect();
    let end = loop {
        // Every live board is parked at or past `t`.
        for s in seats.iter_mut().filter(|s| s.live()) {
            s.board.collect_tx();
        }
        world.advance_to(t);
        // A board left asleep behind `t` with bytes now due: it sleeps up to `t` first.
        for s in seats.iter_mut().filter(|s| s.live()) {
            let behind = s.board.asleep().is_some_and(|(at, _)| at < t);
            if behind && s.board.lines().iter().any(|q| !lock(q).rx.is_empty()) {
                s.board.grant(t);
                if let Err(fate) = s.board.wait(c.stuck_after) {
                    tracing::warn!(board = %s.board.name(), ?fate, "board left the run");
                    s.leave(fate);
                }
                fig.catch_ups += 1;
            }
        }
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
        // (Without the lookahead a sleeping QEMU board is stepped by the quantum as if it ran.)
        let boards_next = seats
            .iter()
            .filter(|s| s.live())
            .try_fold(u64::MAX, |m, s| {
                let sleeping = s.board.asleep().is_some();
                if sleeping && !c.protocol_lookahead {
                    return None;
                }
                s.board.next_event_ns().map(|e| m.min(e))
            });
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
        // A board asleep that its timer does not wake by `next` stays parked: it would only
        // park again, asleep, at `next`.
        granted.clear();
        for s in seats.iter_mut() {
            let stays =
                c.protocol_lookahead && s.board.asleep().is_some_and(|(_, wake)| next < wake);
            granted.push(s.live() && !stays);
            if s.live() && !stays {
                s.board.grant(next);
            } else if s.live() {
                fig.skipped += 1;
            }
        }
        for (s, _) in seats.iter_mut().zip(&granted).filter(|(_, g)| **g) {
            if let Err(fate) = s.board.wait(c.stuck_after) {
                tracing::warn!(board = %s.board.name(), ?fate, "board left the run");
                s.leave(fate);
            }
        }
        t = next;
        fig.barriers += 1;
    };
    let mut cpu = self_cpu_ns().saturating_sub(rig_cpu0);
    for (s, cpu0) in seats.iter_mut().zip(boards_cpu0) {
        if let (Some(now), Some(cpu0)) = (s.board.cpu_ns(), cpu0) {
            fig.board_cpu_ns
                .insert(s.board.name().to_string(), now.saturating_sub(cpu0));
            cpu += now.saturating_sub(cpu0);
        }
        s.board.count(&mut fig);
    }
    fig.finish(t, started.elapsed());
    fig.host_cpu_ns = cpu;
    fig.host_cpu_per_run_s = if t > 0 { cpu as f64 / t as f64 } else { 0.0 };
    (end, fig)
}

/// CPU time (user + system, all threads) the rig's process has used, ns.
fn self_cpu_ns() -> u64 {
    // SAFETY: getrusage fills the struct it is given.
    let mut ru: libc::rusage = unsafe { std::mem::zeroed() };
    // SAFETY: as above.
    if unsafe { libc::getrusage(libc::RUSAGE_SELF, &mut ru) } != 0 {
        return 0;
    }
    let tv = |t: libc::timeval| t.tv_sec as u64 * 1_000_000_000 + t.tv_usec as u64 * 1000;
    tv(ru.ru_utime) + tv(ru.ru_stime)
}

#[cfg(test)]
mod tests;
