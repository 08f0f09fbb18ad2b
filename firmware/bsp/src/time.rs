//! The board's time base: SysTick as a 1 kHz tick plus its counter for sub-millisecond
//! resolution, giving microseconds since reset for defmt timestamps and latency events.
//!
//! SysTick is part of every Cortex-M3, so the same code serves all chips; only the core clock
//! differs. It is used rather than a chip timer because QEMU's lm3s6965 general-purpose timers
//! cannot be read back (their value register is not modelled), while its SysTick can.
use core::sync::atomic::{AtomicU32, Ordering};
use cortex_m::peripheral::{syst::SystClkSource, SCB, SYST};
use cortex_m_rt::exception;

static MILLIS: AtomicU32 = AtomicU32::new(0);
/// SysTick reload value: core clock cycles per millisecond, minus one.
static RELOAD: AtomicU32 = AtomicU32::new(0);
/// Microseconds per SysTick cycle in 0.32 fixed point, so `now_us` needs no division.
static US_PER_CYCLE_Q32: AtomicU32 = AtomicU32::new(0);

/// Starts the time base from the core clock frequency. Called once by the chip's `init`.
pub(crate) fn start(mut syst: SYST, core_clock_hz: u32) {
    let reload = core_clock_hz / 1000 - 1;
    US_PER_CYCLE_Q32.store(
        ((1000u64 << 32) / u64::from(reload + 1)) as u32,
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
    MILLIS.fetch_add(1, Ordering::Relaxed);
}

/// Microseconds since the time base started (wraps after 49 days).
pub fn now_us() -> u64 {
    let reload = RELOAD.load(Ordering::Relaxed);
    if reload == 0 {
        return 0; // before `start`: logs from early init read 0
    }
    cortex_m::interrupt::free(|_| {
        let mut ms = MILLIS.load(Ordering::Relaxed);
        let current = SYST::get_current();
        // The counter may have wrapped after we masked interrupts: its exception is then
        // pending and the counter restarted near `reload`.
        if SCB::is_pendst_pending() && current > reload / 2 {
            ms = ms.wrapping_add(1);
        }
        let elapsed = u64::from(reload - current.min(reload));
        let q32 = u64::from(US_PER_CYCLE_Q32.load(Ordering::Relaxed));
        u64::from(ms) * 1000 + ((elapsed * q32) >> 32)
    })
}

/// Keeps time while interrupts are masked (RTIC's `init` runs so): takes a pending SysTick
/// by hand. Wait loops in `init` call it after each `wfi`, which still wakes on a pending
/// exception with interrupts masked.
pub fn tick_while_masked() {
    if SCB::is_pendst_pending() {
        SCB::clear_pendst();
        MILLIS.fetch_add(1, Ordering::Relaxed);
    }
}

/// Milliseconds since the time base started.
pub fn now_ms() -> u32 {
    MILLIS.load(Ordering::Relaxed)
}
