//! The board's time base: SysTick as a [`TICK_HZ`] tick plus its counter for sub-tick
//! resolution, giving microseconds since reset for defmt timestamps and latency events.
//!
//! SysTick is part of every Cortex-M3, so the same code serves all chips; only the core clock
//! differs. It is used rather than a chip timer because QEMU's lm3s6965 general-purpose timers
//! cannot be read back (their value register is not modelled), while its SysTick can.
//!
//! The tick is 1 kHz, chosen for the robot: the motion loops run at that rate, and the tick
//! bounds how late a timeout is seen. (Under the rig's lockstep clock QEMU's guest time is
//! instructions × 8 ns whatever the tick rate, so the tick costs nothing in accuracy there.)
use core::sync::atomic::{AtomicU32, Ordering};
use cortex_m::peripheral::{syst::SystClkSource, SCB, SYST};
use cortex_m_rt::exception;

/// SysTick interrupts per second.
pub const TICK_HZ: u32 = 1_000;
/// Microseconds per tick.
pub const TICK_US: u32 = 1_000_000 / TICK_HZ;

static TICKS: AtomicU32 = AtomicU32::new(0);
/// SysTick reload value: core clock cycles per tick, minus one.
static RELOAD: AtomicU32 = AtomicU32::new(0);
/// Microseconds per SysTick cycle in 0.32 fixed point, so `now_us` needs no division.
static US_PER_CYCLE_Q32: AtomicU32 = AtomicU32::new(0);

/// Starts the time base from the core clock frequency. Called once by the chip's `init`.
pub(crate) fn start(mut syst: SYST, core_clock_hz: u32) {
    let reload = core_clock_hz / TICK_HZ - 1;
    US_PER_CYCLE_Q32.store(
        ((u64::from(TICK_US) << 32) / u64::from(reload + 1)) as u32,
        Ordering::Relaxed,
    );
    RELOAD.store(reload, Ordering::Relaxed);
    syst.set_clock_source(SystClkSource::Core);
    syst.set_reload(reload);
    syst.clear_current();
    syst.enable_interrupt();
    syst.enable_counter();
}

#[exception]
fn SysTick() {
    TICKS.fetch_add(1, Ordering::Relaxed);
}

/// What [`now_us`] keeps between calls (read and written with interrupts masked only).
struct Reading {
    /// The tick count and counter value it last read.
    ticks: u32,
    current: u32,
    /// The tick count at which it saw the counter reload before the wrap's interrupt was
    /// pending (see [`now_us`]).
    wrap_ahead: Option<u32>,
    /// The value it last returned.
    us: u64,
}

static mut LAST: Reading = Reading {
    ticks: 0,
    current: u32::MAX,
    wrap_ahead: None,
    us: 0,
};

/// Microseconds since the time base started (the tick count wraps after 497 days).
///
/// On the chips the counter's reload and the wrap's pending flag are one event. Under QEMU
/// without `-icount` (a board standing in for hardware on the host clock) the counter reads
/// as reloaded before a host timer raises the interrupt: a reading that sees the counter
/// larger than last time with the same tick count counts that wrap itself until the interrupt
/// does, and the value never steps back (it holds instead). Without that, time would step
/// back by a tick, then jump, and a frame read across the jump would look cut by silence.
pub fn now_us() -> u64 {
    let reload = RELOAD.load(Ordering::Relaxed);
    if reload == 0 {
        return 0; // before `start`: logs from early init read 0
    }
    cortex_m::interrupt::free(|_| {
        let raw = TICKS.load(Ordering::Relaxed);
        let current = SYST::get_current();
        // SAFETY: accessed only here, with interrupts masked: no other access can interleave.
        let last = unsafe { &mut *core::ptr::addr_of_mut!(LAST) };
        let mut ticks = raw;
        // The counter may have wrapped after we masked interrupts: its exception is then
        // pending and the counter restarted near `reload`.
        if SCB::is_pendst_pending() && current > reload / 2 {
            ticks = ticks.wrapping_add(1);
        } else {
            if raw == last.ticks && current > last.current {
                last.wrap_ahead = Some(raw);
            }
            if last.wrap_ahead == Some(raw) {
                ticks = ticks.wrapping_add(1);
            }
        }
        last.ticks = raw;
        last.current = current;
        let elapsed = u64::from(reload - current.min(reload));
        let q32 = u64::from(US_PER_CYCLE_Q32.load(Ordering::Relaxed));
        let now = u64::from(ticks) * u64::from(TICK_US) + ((elapsed * q32) >> 32);
        last.us = last.us.max(now);
        last.us
    })
}

/// Keeps time while interrupts are masked (RTIC's `init` runs so): takes a pending SysTick
/// by hand. Wait loops in `init` call it on every turn, which still sees a pending
/// exception with interrupts masked.
pub fn tick_while_masked() {
    if SCB::is_pendst_pending() {
        SCB::clear_pendst();
        TICKS.fetch_add(1, Ordering::Relaxed);
    }
}

/// Milliseconds since the time base started (wraps after 49 days).
pub fn now_ms() -> u32 {
    (now_us() / 1000) as u32
}
