//! Instruction counting for the Cortex-M3 benches under QEMU (feature `insn-count`, QEMU
//! only): `astar-bench` and `motion-bench` measure code in guest instructions with it.
//!
//! How it counts: SysTick runs free from the core clock, which QEMU derives from guest
//! (virtual) time, so under `-icount` a SysTick interval is a count of guest instructions.
//! [`InsnCounter::start`] times a loop of a known number of instructions (`subs; bne`, 2 a
//! turn) to get instructions per SysTick count; [`InsnCounter::insn`] converts counts with
//! it. Under `-icount shift=3` one instruction is [`NS_PER_INSN`] ns of guest time. The
//! counter is 24 bits wide: one interval must stay under 2^24 counts (about 160 million
//! instructions at QEMU's 10 instructions a count).
use cortex_m::peripheral::{syst::SystClkSource, SYST};

/// Guest time of one instruction under `-icount shift=3`, in ns.
pub const NS_PER_INSN: u64 = 8;

/// Turns of the calibration loop (2 instructions each).
const TURNS: u32 = 500_000;

/// SysTick, free running and calibrated in instructions.
pub struct InsnCounter {
    _syst: SYST,
    cal_ticks: u32,
    milli_insn_per_tick: u32,
}

impl InsnCounter {
    /// Starts SysTick free running from the core clock (reload 2^24 - 1) and calibrates it.
    pub fn start(mut syst: SYST) -> InsnCounter {
        // QEMU derives SysTick's clock from RCC only once RCC is written (see `init`).
        const SYSCTL_RCC: *mut u32 = 0x400F_E060 as *mut u32;
        // SAFETY: RCC is the lm3s6965 run-mode clock configuration register; writing back
        // its value changes nothing but QEMU's SysTick clock derivation.
        unsafe { core::ptr::write_volatile(SYSCTL_RCC, core::ptr::read_volatile(SYSCTL_RCC)) };
        syst.set_clock_source(SystClkSource::Core);
        syst.set_reload(0x00FF_FFFF);
        syst.clear_current();
        syst.enable_counter();
        let t0 = Self::now();
        known_loop(TURNS);
        let cal_ticks = Self::ticks_since(t0).max(1);
        let milli_insn_per_tick = (u64::from(Self::CAL_INSN) * 1000 / u64::from(cal_ticks)) as u32;
        InsnCounter {
            _syst: syst,
            cal_ticks,
            milli_insn_per_tick,
        }
    }

    /// Instructions of the calibration loop.
    pub const CAL_INSN: u32 = 2 * TURNS;

    /// SysTick counts the calibration loop took.
    pub fn cal_ticks(&self) -> u32 {
        self.cal_ticks
    }

    /// Instructions per SysTick count, in 1/1000.
    pub fn milli_insn_per_tick(&self) -> u32 {
        self.milli_insn_per_tick
    }

    /// The SysTick counter now (counts down).
    #[inline(always)]
    pub fn now() -> u32 {
        SYST::get_current()
    }

    /// SysTick counts since `start` (a [`now`](Self::now) reading).
    #[inline(always)]
    pub fn ticks_since(start: u32) -> u32 {
        start.wrapping_sub(SYST::get_current()) & 0x00FF_FFFF
    }

    /// Instructions in `ticks` SysTick counts.
    pub fn insn(&self, ticks: u64) -> u64 {
        ticks * u64::from(self.milli_insn_per_tick) / 1000
    }

    /// Runs `f` and returns its instructions and its result.
    #[inline(always)]
    pub fn time<R>(&self, f: impl FnOnce() -> R) -> (u64, R) {
        let t0 = Self::now();
        let r = f();
        let t = Self::ticks_since(t0);
        (self.insn(u64::from(t)), r)
    }
}

/// Guest µs of `insn` instructions (at [`NS_PER_INSN`]).
pub fn guest_us(insn: u64) -> u64 {
    insn * NS_PER_INSN / 1000
}

#[inline(never)]
fn known_loop(turns: u32) {
    // 2 instructions a turn (subs, bne): 2 × turns instructions.
    // SAFETY: register-only loop.
    unsafe {
        core::arch::asm!(
            "1:",
            "subs {0}, {0}, #1",
            "bne 1b",
            inout(reg) turns => _,
            options(nomem, nostack),
        );
    }
}
