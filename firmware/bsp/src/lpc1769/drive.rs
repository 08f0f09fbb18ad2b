//! The MF board's drive I/O on the LPC1769: the chip's one QEI for the left encoder, two
//! capture inputs decoded in their interrupt for the right one, and the motor control PWM
//! (MCPWM) for the two H-bridges.
//!
//! Assumed wiring (from the seed's board description; adjust to the schematic):
//! - left encoder: MCI0 (P1.20) = A, MCI1 (P1.23) = B, on the QEI in ×4 mode;
//! - right encoder: CAP3.0 (P0.23) = A, CAP3.1 (P0.24) = B: Timer 3 captures both edges of both
//!   signals and its interrupt (`TIMER3`, outside RTIC, at the highest priority, touching only
//!   an atomic) steps a ×4 quadrature decoder from the two pin levels. At the default 0.5 m/s
//!   with 14 400 counts per 55 mm wheel turn that is 42 000 interrupts a second of ~40 cycles:
//!   about 1.4 % of the 120 MHz core;
//! - H-bridges driven sign-magnitude (PWM + direction): left PWM on MCOA0 (P1.19), direction
//!   on P1.22 (GPIO); right PWM on MCOA1 (P1.25), direction on P1.28 (GPIO); 20 kHz
//!   edge-aligned (PCLK 30 MHz / 1500), above hearing and well within common H-bridges.
use core::sync::atomic::{AtomicI32, AtomicU8, Ordering};

use super::{modify, read, write, PCONP};

const QEI: usize = 0x400B_C000;
const QEICON: usize = QEI;
const QEICONF: usize = QEI + 0x008;
const QEIPOS: usize = QEI + 0x00C;
const QEIMAXPOS: usize = QEI + 0x010;

const TIMER3_BASE: usize = 0x4009_4000;
const T3IR: usize = TIMER3_BASE;
const T3TCR: usize = TIMER3_BASE + 0x004;
const T3CCR: usize = TIMER3_BASE + 0x028;

const MCPWM: usize = 0x400B_8000;
const MCCON_SET: usize = MCPWM + 0x004;
const MCCON_CLR: usize = MCPWM + 0x008;
const MCLIM0: usize = MCPWM + 0x024;
const MCLIM1: usize = MCPWM + 0x028;
const MCMAT0: usize = MCPWM + 0x030;
const MCMAT1: usize = MCPWM + 0x034;

const PINSEL1: usize = 0x4002_C004;
const PINSEL3: usize = 0x4002_C00C;
const FIO0PIN: usize = 0x2009_C014;
const FIO1DIR: usize = 0x2009_C020;
const FIO1SET: usize = 0x2009_C038;
const FIO1CLR: usize = 0x2009_C03C;

/// MCPWM period in PCLK ticks: 30 MHz / 1500 = 20 kHz.
const PWM_TICKS: u32 = 1500;
const LEFT_DIR: u32 = 1 << 22;
const RIGHT_DIR: u32 = 1 << 28;

/// The right encoder's count, stepped by the capture interrupt.
static RIGHT_COUNT: AtomicI32 = AtomicI32::new(0);
/// Its last A/B levels (bit 1 = A, bit 0 = B).
static RIGHT_AB: AtomicU8 = AtomicU8::new(0);

fn right_levels() -> u8 {
    let pins = read(FIO0PIN);
    (((pins >> 23) & 1) << 1 | ((pins >> 24) & 1)) as u8
}

/// Count change from the previous A/B state (index `prev << 2 | new`): ±1 per edge, 0 for
/// no change or a missed edge (both signals changed).
const QUADRATURE: [i8; 16] = [0, -1, 1, 0, 1, 0, 0, -1, -1, 0, 0, 1, 0, 1, -1, 0];

/// Timer 3 capture interrupt: one edge of the right encoder's A or B.
#[no_mangle]
unsafe extern "C" fn TIMER3() {
    write(T3IR, (1 << 4) | (1 << 5)); // clear CR0 and CR1
    let new = right_levels();
    let prev = RIGHT_AB.swap(new, Ordering::Relaxed);
    let step = QUADRATURE[usize::from(prev << 2 | new) & 0xF];
    RIGHT_COUNT.fetch_add(i32::from(step), Ordering::Relaxed);
}

/// The encoder counters: the QEI's position (left) and the capture-decoded count (right).
pub struct EncoderInputs {
    _private: (),
}

/// The two H-bridges on MCPWM channels 0 and 1.
pub struct MotorOutputs {
    _private: (),
}

pub(super) fn init() -> (EncoderInputs, MotorOutputs) {
    // Power the QEI (bit 18), MCPWM (bit 17) and Timer 3 (bit 23).
    modify(PCONP, |v| v | (1 << 17) | (1 << 18) | (1 << 23));
    // P1.19 MCOA0, P1.20 MCI0, P1.23 MCI1, P1.25 MCOA1 (function 1); P1.22 and P1.28 GPIO.
    modify(PINSEL3, |v| {
        let clear =
            (0b11 << 6) | (0b11 << 8) | (0b11 << 12) | (0b11 << 14) | (0b11 << 18) | (0b11 << 24);
        (v & !clear) | (0b01 << 6) | (0b01 << 8) | (0b01 << 14) | (0b01 << 18)
    });
    // P0.23 CAP3.0, P0.24 CAP3.1 (function 3).
    modify(PINSEL1, |v| {
        (v & !((0b11 << 14) | (0b11 << 16))) | (0b11 << 14) | (0b11 << 16)
    });
    modify(FIO1DIR, |v| v | LEFT_DIR | RIGHT_DIR);

    // QEI: ×4 (CAPMODE), full 32-bit range, position reset.
    write(QEICONF, 1 << 2);
    write(QEIMAXPOS, u32::MAX);
    write(QEICON, 1);

    // Timer 3: capture and interrupt on both edges of CAP3.0 and CAP3.1.
    RIGHT_AB.store(right_levels(), Ordering::Relaxed);
    write(T3CCR, 0b11_1111);
    write(T3IR, 0x3F);
    write(T3TCR, 1);
    // SAFETY: TIMER3 is not bound by the RTIC app; its handler only touches atomics.
    unsafe { cortex_m::peripheral::NVIC::unmask(super::pac::Interrupt::TIMER3) };

    // MCPWM channels 0 and 1: edge-aligned, passive low, outputs off (MAT = LIM).
    write(MCCON_CLR, 0xFFFF_FFFF);
    write(MCLIM0, PWM_TICKS);
    write(MCLIM1, PWM_TICKS);
    write(MCMAT0, PWM_TICKS);
    write(MCMAT1, PWM_TICKS);
    write(MCCON_SET, (1 << 0) | (1 << 8)); // RUN0, RUN1
    (
        EncoderInputs { _private: () },
        MotorOutputs { _private: () },
    )
}

impl crate::Encoders for EncoderInputs {
    fn counts(&mut self) -> Option<(i32, i32)> {
        Some((read(QEIPOS) as i32, RIGHT_COUNT.load(Ordering::Relaxed)))
    }
}

/// `MAT` for a duty in 1/10000: the output is active from `MAT` to `LIM`.
fn mat_for(duty: i16) -> u32 {
    let d = u32::from(duty.unsigned_abs().min(io_link::DUTY_FULL_SCALE as u16));
    PWM_TICKS - d * PWM_TICKS / io_link::DUTY_FULL_SCALE as u32
}

impl crate::Motors for MotorOutputs {
    fn set(&mut self, left: i16, right: i16) {
        for (duty, dir) in [(left, LEFT_DIR), (right, RIGHT_DIR)] {
            if duty < 0 {
                write(FIO1CLR, dir);
            } else {
                write(FIO1SET, dir);
            }
        }
        // Shadow registers: both take effect at the end of the current period.
        write(MCMAT0, mat_for(left));
        write(MCMAT1, mat_for(right));
    }
}
