//! Keeping the one clock while the guest sleeps in `wfi`.
//!
//! Under `-icount shift=3,sleep=off` a `wfi` halts the vCPU and QEMU's main loop, once every
//! vCPU is idle, adds the time to the earliest `QEMU_CLOCK_VIRTUAL` deadline to its clock (the
//! *icount bias*) at once (`icount_start_warp_timer`). Under icount the virtual clock's timers
//! run on the vCPU thread, between two runs of the vCPU, with QEMU's big lock held
//! (`icount_handle_deadline`); the main loop never runs them. Three things make a sleep exact
//! for the rig:
//!
//! 1. **The jump is accounted.** The plugin's clock is instructions × 8 ns plus the bias
//!    gained since the run began ([`Sleep::slept_ns`]). The first block the vCPU enters after
//!    a `wfi` (the gate is forced to fire there) reads the bias back, before any of its
//!    instructions can stamp a byte.
//! 2. **The jump stops at the horizon.** The *alarm*, a QEMU timer on the virtual clock, is
//!    armed at the rig's horizon while the vCPU sleeps: QEMU's jump goes to the earliest of
//!    the guest's own deadline (its SysTick) and the horizon, never past it (the alarm is due
//!    count brought up to date first, see [`Sleep::going_to_sleep`]). A `wfi` reached at or past the horizon
//!    first parks there, as the gate would.
//! 3. **A board asleep at the horizon parks there.** The alarm's callback finds the vCPU
//!    halted. It publishes the time, the guest's next timer deadline (when it wakes on its
//!    own) and the UARTs' flag registers, queues a no-op on the vCPU's work list (QEMU does
//!    not count a vCPU with queued work idle, so the main loop does not jump the clock),
//!    releases the big lock and parks *asleep*. The main loop runs meanwhile: it reads what the rig injects, as for a
//!    running board (the rig waits until QEMU has read it), and a byte's interrupt wakes the
//!    vCPU at the parked time. With the grant the callback takes the lock back and moves the
//!    alarm to the new horizon.
//!
//! A board asleep costs no instructions, and the rig knows it cannot transmit before it
//! wakes: when every board sleeps the rig steps straight to the next wake or delivery.
use std::ffi::c_void;
use std::sync::atomic::Ordering::Relaxed;
use std::sync::atomic::{AtomicBool, AtomicU64};
use std::sync::OnceLock;

use lockstep::NS_PER_INSN;

use crate::internals::{Qemu, Timer};

/// Sleep bookkeeping of the one vCPU.
pub struct Sleep {
    qemu: &'static Qemu,
    alarm: OnceLock<Timer>,
    /// The bias when the run began (the first block), ns.
    bias0: OnceLock<i64>,
    /// Set before a `wfi` executes; cleared by the first block after the wake.
    pending: AtomicBool,
    /// Guest time spent asleep so far (bias gained since the start), ns.
    pub slept_ns: AtomicU64,
}

/// Horizons from here on are "never" (a released node): no alarm.
const NEVER_NS: u64 = i64::MAX as u64 / 2;

impl Sleep {
    /// Sleep bookkeeping with QEMU's functions.
    pub fn new(qemu: &'static Qemu) -> Sleep {
        Sleep {
            qemu,
            alarm: OnceLock::new(),
            bias0: OnceLock::new(),
            pending: AtomicBool::new(false),
            slept_ns: AtomicU64::new(0),
        }
    }

    fn alarm(&self) -> &Timer {
        self.alarm
            .get_or_init(|| self.qemu.timer(on_alarm, std::ptr::null_mut()))
    }

    /// The bias when the run began (read on the vCPU the first time).
    fn bias0(&self) -> i64 {
        *self.bias0.get_or_init(|| self.qemu.bias_ns(true))
    }

    /// Arms the alarm at `at_ns` of the one clock.
    fn alarm_at(&self, at_ns: u64) {
        if at_ns < NEVER_NS {
            self.alarm().set(at_ns as i64 + self.bias0());
        }
    }

    /// Before a `wfi` executes, with the horizon at `horizon_ns` (ahead of the vCPU).
    ///
    /// QEMU's main loop may jump the clock as soon as the vCPU is halted, before the vCPU
    /// thread has added the instructions of its last run to QEMU's count: a jump computed from
    /// that count would overshoot by them. The count is brought up to date first.
    pub fn going_to_sleep(&self, horizon_ns: u64) {
        self.bias0();
        self.qemu.icount_update();
        self.pending.store(true, Relaxed);
        self.alarm_at(horizon_ns);
    }

    /// Hands the bytes staged with the last grant to the UARTs. `lock`: take QEMU's big lock
    /// for it (a running board, parked in a block callback; a board parked asleep holds it).
    /// Bytes a UART has no room for (the rig stages only what the flag register allowed) are
    /// counted as a fault.
    pub fn receive_staged(&self, port: &lockstep::PluginPort, lock: bool) {
        let staged = [0, 1, 2].map(|u| port.staged_rx(u));
        if staged.iter().all(|b| b.is_empty()) {
            return;
        }
        let hand = || {
            staged
                .iter()
                .enumerate()
                .filter(|(_, b)| !b.is_empty())
                .any(|(u, b)| self.qemu.serial_receive(u, b) < b.len())
        };
        let short = if lock {
            self.qemu.with_big_lock(hand)
        } else {
            hand()
        };
        if short {
            port.count_slip();
        }
    }

    /// At every gate (block entry): after a `wfi`, accounts the time QEMU jumped.
    pub fn woke(&self, s: &crate::State) {
        if !self.pending.load(Relaxed) {
            self.bias0();
            return;
        }
        self.pending.store(false, Relaxed);
        self.alarm().clear();
        let slept = (self.qemu.bias_ns(true) - self.bias0()).max(0) as u64;
        let before = self.slept_ns.swap(slept, Relaxed);
        if slept > before {
            s.port
                .lock()
                .unwrap_or_else(|e| e.into_inner())
                .count_nap(slept - before);
        }
    }
}

/// The alarm, on the vCPU thread between two runs of the vCPU, with QEMU's big lock held:
/// the vCPU reached the horizon asleep; park it there.
unsafe extern "C" fn on_alarm(_opaque: *mut c_void) {
    let s = crate::state();
    let Some(z) = &s.sleep else { return };
    if !z.pending.load(Relaxed) || s.released.load(Relaxed) {
        return; // awake: its gate keeps the barrier
    }
    if !z.qemu.all_idle() {
        // Its own timer woke it at the horizon too: its first block parks it there.
        return;
    }
    let q = z.qemu;
    let mut port = s.port.lock().unwrap_or_else(|e| e.into_inner());
    let insns = crate::icount(s, 0);
    let slept = (q.bias_ns(false) - z.bias0()).max(0) as u64;
    let now = insns * NS_PER_INSN + slept;
    let horizon = s.horizon_ns.load(Relaxed);
    if q.icount_raw() as u64 != insns || now != horizon {
        port.count_slip();
    }
    // The guest's own next deadline, without the alarm's.
    z.alarm().clear();
    let wake = q
        .next_deadline_ns()
        .map_or(u64::MAX, |d| now.saturating_add(d));
    let watched = port.watched();
    for u in 0..crate::UART_DR.len() {
        if watched & (1 << u) != 0 {
            port.publish_flags(u, q.read_u32(crate::UART_DR[u] + crate::UART_FR));
        }
    }
    match port.park_asleep(now, wake) {
        Some(grant) => {
            // What is due now goes into the UARTs at once; an interrupt it raises wakes the
            // vCPU here, at the parked time.
            z.receive_staged(&port, false);
            s.horizon_ns.store(grant.horizon_ns, Relaxed);
            z.alarm_at(grant.horizon_ns);
        }
        None => {
            s.released.store(true, Relaxed);
            z.alarm().clear();
        }
    }
}
