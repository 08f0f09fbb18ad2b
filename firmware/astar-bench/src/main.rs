//! Cortex-M3 bench of the IA path finder, for QEMU's lm3s6965evb (64 KB RAM, as the IA's
//! LPC1769 has). Run it with the instruction counter (`-icount shift=3`: one guest
//! instruction = 8 ns of guest time):
//!
//! ```sh
//! qemu-system-arm -machine lm3s6965evb -cpu cortex-m3 -nographic \
//!   -icount shift=3,align=off,sleep=off -semihosting-config enable=on,target=native \
//!   -kernel target/thumbv7m-none-eabi/release/astar-bench
//! ```
//!
//! How it counts: [`bsp::insn_count`] (shared with `motion-bench`): SysTick runs free from
//! the core clock, which QEMU derives from guest (virtual) time, so under `-icount` a SysTick
//! interval is a count of guest instructions, calibrated against a loop of a known number of
//! instructions. The bench times each query and prints instructions, guest µs (instructions ×
//! 8 ns, QEMU's clock) and µs on the IA's 120 MHz LPC1769 counting one instruction as one
//! cycle (instructions / 120 µs, a lower bound: loads, taken branches and flash wait states cost
//! more cycles on the real chip). RAM: the planner's size, and the stack's high-water mark (the stack
//! is painted before the runs and scanned after). The image exits 0 when every query gave the
//! expected kind of answer.
//!
//! Build: `cd firmware && ../scripts/fw-cargo build --release -p astar-bench` (the firmware
//! profile, `opt-level = "s"`; `CARGO_PROFILE_RELEASE_OPT_LEVEL=3` for the speed-optimised
//! figure).
#![no_std]
#![no_main]

use bsp as _; // vector table, panic handler, defmt logger
use bsp::insn_count::{guest_us, InsnCounter};
use core::ptr::{addr_of, addr_of_mut};
use cortex_m_rt::entry;
use pathfinding::{table2015, Planner100, Planner50, Point, Resolution};
use semihosting::println;

static mut PLANNER50: Planner50 = Planner50::new();
static mut PLANNER100: Planner100 = Planner100::new();

const PAINT: u32 = 0xA5A5_A5A5;

extern "C" {
    static mut __ebss: u32;
    static _stack_start: u32;
}

#[entry]
fn main() -> ! {
    // Paint the free RAM between .bss and the current stack pointer (less a margin).
    let sp = cortex_m::register::msp::read();
    let bottom = addr_of_mut!(__ebss) as usize;
    let top = addr_of!(_stack_start) as usize;
    let mut a = (bottom + 3) & !3;
    while a + 64 < sp as usize {
        unsafe { core::ptr::write_volatile(a as *mut u32, PAINT) };
        a += 4;
    }

    let cp = cortex_m::Peripherals::take().unwrap();
    let counter = InsnCounter::start(cp.SYST);
    let m = counter.milli_insn_per_tick();
    println!(
        "calibration: {} instructions in {} SysTick counts: {}.{:03} instructions/count",
        InsnCounter::CAL_INSN,
        counter.cal_ticks(),
        m / 1000,
        m % 1000
    );
    let report = |name: &str, insn: u64, detail: &dyn core::fmt::Display| {
        // The IA's LPC1769 at 120 MHz (DESIGN.md), one instruction a cycle.
        println!(
            "{name}: {insn} instructions = {} us guest, >= {} us on the IA's 120 MHz LPC1769 ({detail})",
            guest_us(insn),
            insn / 120
        );
    };

    let planner50 = unsafe { &mut *addr_of_mut!(PLANNER50) };
    let planner100 = unsafe { &mut *addr_of_mut!(PLANNER100) };
    let q = table2015::WORST_50MM;
    let mut ok = true;

    let Ok(mut map50) = table2015::map(Resolution::Mm50, 150) else {
        bsp::exit(false)
    };
    // An opponent robot's size (radius 150 mm), moved to another place: the old and the new
    // discs' cells and moves are rebuilt.
    let big = pathfinding::Circle::new(Point::new(1500, 1000), 150);
    let _ = map50.set_opponents(&[big]);
    let moved = pathfinding::Circle::new(Point::new(1600, 1000), 150);
    let (t, r) = counter.time(|| map50.set_opponents(&[moved]));
    ok &= r.is_ok();
    report(
        "set_opponents_50mm (1 opponent of radius 150 mm, moved)",
        t,
        &"blocked cells and moves rebuilt",
    );
    let (t, r) = counter.time(|| map50.set_opponents(&[q.opponent]));
    ok &= r.is_ok();
    report(
        "set_opponents_50mm (the worst query's opponent)",
        t,
        &"blocked cells and moves rebuilt",
    );

    let (t, r) = counter.time(|| planner50.plan(&map50, q.from, q.to));
    ok &= r.is_err();
    report(
        "astar_50mm_worst (table2015::WORST_50MM: unreachable target, the most cells reachable)",
        t,
        &Expanded(planner50.expanded(), r.is_err()),
    );

    let _ = map50.set_opponents(&[]);
    let (t, r) =
        counter.time(|| planner50.plan(&map50, Point::new(175, 175), Point::new(2375, 1825)));
    ok &= r.is_ok();
    report(
        "astar_50mm_worst_reachable (175,175)->(2375,1825), the sampled worst path",
        t,
        &Expanded(planner50.expanded(), r.is_err()),
    );

    let _ = map50.set_opponents(&[]);
    let (t, r) =
        counter.time(|| planner50.plan(&map50, Point::new(200, 1000), Point::new(1300, 600)));
    ok &= r.is_ok();
    report(
        "astar_50mm_start_to_stand (200,1000)->(1300,600)",
        t,
        &Expanded(planner50.expanded(), r.is_err()),
    );

    let (t, r) = counter.time(|| planner50.flood(&map50, Point::new(200, 1000)));
    ok &= r.is_ok();
    report(
        "flood_50mm (costs to every cell, for action scoring)",
        t,
        &Expanded(planner50.expanded(), r.is_err()),
    );

    let Ok(map100) = table2015::map(Resolution::Mm100, 150) else {
        bsp::exit(false)
    };
    let (t, r) = counter.time(|| planner100.flood(&map100, Point::new(2800, 200)));
    ok &= r.is_ok();
    report(
        "flood_100mm (every reachable cell: the 100 mm grid's upper bound)",
        t,
        &Expanded(planner100.expanded(), r.is_err()),
    );

    // One strategy selection: the 2015 table priced by one flood from the start zone.
    let Ok(mut brain) = strategy::Strategy::new(
        &strategy::game2015::ACTIONS,
        strategy::Config::new(strategy::Robot::Big, strategy::Colour::Yellow),
    ) else {
        bsp::exit(false)
    };
    let (t, r) = counter.time(|| brain.select(0, strategy::game2015::START, &map50, planner50));
    ok &= r.is_some();
    report(
        "strategy_select_2015 (10 actions, one flood)",
        t,
        &Expanded(planner50.expanded(), r.is_none()),
    );

    // RAM.
    let mut low = (bottom + 3) & !3;
    while low < sp as usize && unsafe { core::ptr::read_volatile(low as *const u32) } == PAINT {
        low += 4;
    }
    println!(
        "ram: Planner50 {} B, Planner100 {} B, Map {} B, Strategy {} B, stack high-water {} B, statics (.data+.bss) {} B of 64 KB",
        core::mem::size_of::<Planner50>(),
        core::mem::size_of::<Planner100>(),
        core::mem::size_of::<pathfinding::Map>(),
        core::mem::size_of::<strategy::Strategy>(),
        top - low,
        bottom - 0x2000_0000,
    );
    println!(
        "astar-bench: {}",
        if ok { "ok" } else { "UNEXPECTED RESULT" }
    );
    bsp::exit(ok)
}

struct Expanded(u16, bool);

impl core::fmt::Display for Expanded {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        write!(
            f,
            "{} cells expanded, {}",
            self.0,
            if self.1 { "no path" } else { "path found" }
        )
    }
}
