//! Cortex-M3 bench of the MF board's motion controller (`motion`, soft-float `f32`), for QEMU's
//! lm3s6965evb. Run it with the instruction counter (`-icount shift=3`: one guest instruction
//! = 8 ns of guest time):
//!
//! ```sh
//! qemu-system-arm -machine lm3s6965evb -cpu cortex-m3 -nographic \
//!   -icount shift=3,align=off,sleep=off -semihosting-config enable=on,target=native \
//!   -kernel target/thumbv7m-none-eabi/release/motion-bench
//! ```
//!
//! How it counts: [`bsp::insn_count`] (shared with `astar-bench`): SysTick runs free from the
//! core clock, which QEMU derives from guest time, so under `-icount` a SysTick interval is a
//! count of guest instructions, calibrated against a loop of a known number of instructions;
//! the soft-float functions the step uses are timed alone; then every
//! [`Controller::step`] of a whole `Goto` (turn in place, curve, cruise, decelerate, hold) is
//! timed alone, against a crude plant computed outside the timed region. It prints the mean and worst step in instructions and guest µs, and the CPU share
//! at 1 kHz and 500 Hz counting one instruction as one cycle of a 120 MHz LPC1769 (a lower
//! bound: loads, branches and flash wait states cost more cycles on the real chip).
#![no_std]
#![no_main]

use bsp as _; // vector table, panic handler, defmt logger
use bsp::insn_count::InsnCounter;
use cortex_m_rt::entry;
use motion::{Config, Controller, MotionState, Order, Pose};
use semihosting::println;

/// A crude differential drive outside the timed region: each wheel's speed follows
/// `duty × 1000 mm/s` with a 50 ms lag; counts accumulate with their fraction.
struct Plant {
    speed: [f32; 2],
    travel_counts: [f32; 2],
}

impl Plant {
    fn step(&mut self, duty: [f32; 2], dt: f32, counts_per_mm: f32) -> (i32, i32) {
        for ((speed, travel), duty) in self.speed.iter_mut().zip(&mut self.travel_counts).zip(duty)
        {
            *speed += (duty * 1000.0 - *speed) * dt / 0.05;
            *travel += *speed * dt * counts_per_mm;
        }
        (self.travel_counts[0] as i32, self.travel_counts[1] as i32)
    }
}

#[entry]
fn main() -> ! {
    let cp = cortex_m::Peripherals::take().unwrap();
    let counter = InsnCounter::start(cp.SYST);
    let milli_insn_per_tick = counter.milli_insn_per_tick();
    println!(
        "calibration: {} instructions in {} SysTick counts: {}.{:03} instructions/count",
        InsnCounter::CAL_INSN,
        counter.cal_ticks(),
        milli_insn_per_tick / 1000,
        milli_insn_per_tick % 1000
    );
    let insn = |ticks: u64| counter.insn(ticks);

    // What the step is made of: the soft-float maths it calls, each timed alone.
    let bb = core::hint::black_box;
    let mut x = 0.7f32;
    let mut time_fn = |name: &str, f: &dyn Fn(f32) -> f32| {
        let t0 = InsnCounter::now();
        for _ in 0..100 {
            x = bb(f(bb(x)));
        }
        let t = InsnCounter::ticks_since(t0);
        println!("{}: {} instructions", name, insn(u64::from(t)) / 100);
        x = 0.7;
    };
    time_fn("f32 mul+add", &|v| v * 1.0001 + 0.0001);
    time_fn("f32 div", &|v| v / 1.0001);
    time_fn("sqrtf", &|v| libm::sqrtf(v + 1.0));
    time_fn("sinf", &|v| libm::sinf(v));
    time_fn("sincosf", &|v| {
        let (s, c) = libm::sincosf(v);
        s + c - 0.7
    });
    time_fn("atan2f", &|v| libm::atan2f(v, 0.3));
    time_fn("motion::trig::sin_cos", &|v| {
        let (s, c) = motion::trig::sin_cos(v);
        s + c - 0.7
    });

    let config = Config::DEFAULT;
    let Ok(mut ctl) = Controller::new(config) else {
        bsp::exit(false)
    };
    ctl.set_pose(Pose::new(1000.0, 700.0, 0.0));
    let counts_per_mm = 1.0 / config.mm_per_count();
    let mut plant = Plant {
        speed: [0.0; 2],
        travel_counts: [0.0; 2],
    };
    let mut counts = (0, 0);
    ctl.step(0, 0);
    // Behind and to the left: turn in place first, then curve, cruise, brake, hold.
    let ok_order = ctl
        .command(Order::Goto {
            x_mm: 400.0,
            y_mm: 1200.0,
        })
        .is_ok();

    let (mut total, mut worst, mut best, mut steps) = (0u64, 0u32, u32::MAX, 0u32);
    let (mut turning, mut turning_total) = (0u32, 0u64);
    let mut arrived_at = None;
    for n in 0..4000u32 {
        let t0 = InsnCounter::now();
        let d = ctl.step(counts.0, counts.1);
        let t = InsnCounter::ticks_since(t0);
        total += u64::from(t);
        worst = worst.max(t);
        best = best.min(t);
        steps += 1;
        if ctl.telemetry().turning_in_place {
            turning += 1;
            turning_total += u64::from(t);
        }
        if arrived_at.is_none() && ctl.state() == MotionState::Arrived {
            arrived_at = Some(n);
        }
        counts = plant.step([d.left, d.right], config.period_s, counts_per_mm);
    }
    let mean = insn(total) / u64::from(steps);
    let worst_i = insn(u64::from(worst));
    println!(
        "control_step: mean {} instructions = {} us guest, worst {} = {} us, best {} ({} steps of a Goto; {} turning in place at mean {})",
        mean,
        mean * 8 / 1000,
        worst_i,
        worst_i * 8 / 1000,
        insn(u64::from(best)),
        steps,
        turning,
        insn(turning_total) / u64::from(turning.max(1)),
    );
    for hz in [1000u64, 500] {
        // Share of a 120 MHz core, one instruction = one cycle (lower bound), in 0.01 %.
        let share = |i: u64| i * hz * 10_000 / 120_000_000;
        println!(
            "cpu share at {} Hz on a 120 MHz LPC1769: mean {}.{:02} %, worst {}.{:02} % (guest time at 8 ns/instruction: worst {}.{:02} %)",
            hz,
            share(mean) / 100,
            share(mean) % 100,
            share(worst_i) / 100,
            share(worst_i) % 100,
            worst_i * 8 * hz / 100_000 / 100,
            worst_i * 8 * hz / 100_000 % 100,
        );
    }
    let ok = ok_order && arrived_at.is_some();
    let p = ctl.pose();
    println!(
        "goto (400, 1200): {} after {} steps, odometry ({}, {}) mm",
        if arrived_at.is_some() {
            "arrived"
        } else {
            "NOT ARRIVED"
        },
        arrived_at.unwrap_or(0),
        p.x_mm as i32,
        p.y_mm as i32
    );
    println!(
        "motion-bench: {}",
        if ok { "ok" } else { "UNEXPECTED RESULT" }
    );
    bsp::exit(ok)
}
