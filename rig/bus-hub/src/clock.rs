//! The hub's time base: nanoseconds since the start of the run.
//!
//! Every time in this crate is a `u64` count of nanoseconds since the run started ("run time"),
//! named `*_ns`. Nanoseconds rather than microseconds so that character times at non-round baud
//! rates (86 805.5 ns at 115 200 baud, 8N1) do not accumulate rounding drift over a burst;
//! [`WireEvent::start_us`](crate::WireEvent::start_us) and friends convert for display.

use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;
use std::time::Instant;

/// A source of run time.
pub trait Clock: Send {
    /// Nanoseconds since the start of the run.
    fn now_ns(&self) -> u64;

    /// Virtual clocks jump to `t_ns` (never backwards) and return `true`; real clocks cannot be
    /// moved and return `false`. The hub's run loop uses this to run in virtual time (no sleeping).
    fn advance_to(&self, _t_ns: u64) -> bool {
        false
    }

    /// Whether this clock is virtual (see [`Clock::advance_to`]).
    fn is_virtual(&self) -> bool {
        false
    }
}

/// The real clock: `CLOCK_MONOTONIC` (via [`Instant`]) since the clock was created.
#[derive(Debug, Clone, Copy)]
pub struct MonotonicClock {
    start: Instant,
}

impl MonotonicClock {
    /// A clock whose zero is now.
    pub fn new() -> Self {
        Self {
            start: Instant::now(),
        }
    }

    /// A clock whose zero is `start` (to share one time base between components).
    pub fn starting_at(start: Instant) -> Self {
        Self { start }
    }

    /// The instant of run time zero.
    pub fn start(&self) -> Instant {
        self.start
    }
}

impl Default for MonotonicClock {
    fn default() -> Self {
        Self::new()
    }
}

impl Clock for MonotonicClock {
    fn now_ns(&self) -> u64 {
        // u64 nanoseconds cover 584 years.
        self.start.elapsed().as_nanos() as u64
    }
}

/// A manual (virtual) clock for deterministic tests and the native virtual-time mode.
///
/// Clones share the same time, so a test keeps one clone and hands another to the hub.
#[derive(Debug, Clone, Default)]
pub struct ManualClock {
    now: Arc<AtomicU64>,
}

impl ManualClock {
    /// A manual clock at t = 0.
    pub fn new() -> Self {
        Self::default()
    }

    /// Sets the time. Moving backwards is ignored (run time is monotonic).
    pub fn set_ns(&self, t_ns: u64) {
        self.now.fetch_max(t_ns, Ordering::SeqCst);
    }

    /// Advances the time by `dt_ns`.
    pub fn advance_ns(&self, dt_ns: u64) {
        self.now.fetch_add(dt_ns, Ordering::SeqCst);
    }
}

impl Clock for ManualClock {
    fn now_ns(&self) -> u64 {
        self.now.load(Ordering::SeqCst)
    }

    fn advance_to(&self, t_ns: u64) -> bool {
        self.set_ns(t_ns);
        true
    }

    fn is_virtual(&self) -> bool {
        true
    }
}
