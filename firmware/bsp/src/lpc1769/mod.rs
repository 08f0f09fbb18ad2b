//! NXP LPC1769 (Cortex-M3, 120 MHz, 512 KB flash, 64 KB RAM): the IA and MF boards.
//!
//! Builds here; runs only on a real board (no probe is attached to this machine).
//! Assumed wiring (from the seed's board description; adjust to the schematic):
//! - UART1 (P0.15 TXD1, P0.16 RXD1): the RS485 bus, with the transceiver's DE on RTS1
//!   (P0.22) driven by the UART's hardware RS485 direction control;
//! - UART3 (P0.0 TXD3, P0.1 RXD3): the auxiliary port (AX-12 bus on MF, XBee on IA);
//! - P0.4..P0.7: the four address switches, closed = low, internal pull-ups on;
//! - P2.0..P2.5: PWM1.1..PWM1.6, the six hobby-servo outputs (20 ms period).
//!
//! Logs go over RTT (defmt-rtt) to the debug probe.
mod drive;
mod panel;

use crate::uart16550::{Divisor, Uart16550};
use core::ptr::{read_volatile, write_volatile};
pub use drive::{EncoderInputs, MotorOutputs};
use io_link::{BoardKind, Straps};
pub use panel::{LedPins, PanelPins, PanelPinsRx};

/// The minimal device table RTIC needs (interrupts numbered as in UM10360 table 50), the
/// UARTs named by role: UART1 is `BUS_UART`, UART3 is `AUX_UART`; EINT3 (which the GPIO
/// interrupts share) is `INPUTS`, the board's input pins.
pub mod pac {
    device_table!(prio_bits: 5, vectors: [
        WDT, TIMER0, TIMER1, TIMER2, TIMER3, UART0, BUS_UART, UART2, AUX_UART, PWM1, I2C0, I2C1, I2C2,
        SPI, SSP0, SSP1, PLL0, RTC, EINT0, EINT1, EINT2, INPUTS, ADC, BOD, USB, CAN, DMA, I2S,
        ENET, RIT, MCPWM, QEI, PLL1, USBACTIVITY, CANACTIVITY,
    ]);
}

pub use crate::uart16550::Uart16550 as Uart;

/// The chip this layer drives, as logged at boot.
pub const CHIP: &str = "LPC1769";

/// Core clock after `init`: 12 MHz crystal × PLL0 (M = 15, N = 1) = 360 MHz, / 3.
pub const CORE_CLOCK_HZ: u32 = 120_000_000;
/// Peripheral clock of the UARTs: CCLK / 4 (the reset value of PCLKSEL).
const PCLK_HZ: u32 = CORE_CLOCK_HZ / 4;

const SC: usize = 0x400F_C000;
const FLASHCFG: usize = SC;
const PLL0CON: usize = SC + 0x080;
const PLL0CFG: usize = SC + 0x084;
const PLL0STAT: usize = SC + 0x088;
const PLL0FEED: usize = SC + 0x08C;
const CCLKCFG: usize = SC + 0x104;
const CLKSRCSEL: usize = SC + 0x10C;
const SCS: usize = SC + 0x1A0;
const PCONP: usize = SC + 0x0C4;
const PINSEL0: usize = 0x4002_C000;
const PINSEL1: usize = 0x4002_C004;
const FIO0DIR: usize = 0x2009_C000;
const FIO0PIN: usize = 0x2009_C014;
const PINSEL4: usize = 0x4002_C010;
const PWM1: usize = 0x4001_8000;
const UART1_BASE: usize = 0x4001_0000;
const UART3_BASE: usize = 0x4009_C000;
const U1RS485CTRL: usize = UART1_BASE + 0x4C;

fn write(addr: usize, value: u32) {
    // SAFETY: only called with the LPC1769 system-control, pin and UART registers above.
    unsafe { write_volatile(addr as *mut u32, value) }
}

fn read(addr: usize) -> u32 {
    // SAFETY: as for `write`.
    unsafe { read_volatile(addr as *const u32) }
}

fn modify(addr: usize, f: impl FnOnce(u32) -> u32) {
    write(addr, f(read(addr)));
}

fn pll0_feed() {
    write(PLL0FEED, 0xAA);
    write(PLL0FEED, 0x55);
}

/// Switches the core from the 4 MHz internal oscillator to 120 MHz from the 12 MHz crystal
/// (UM10360 §4.5.13: the PLL0 set-up sequence).
fn clock_init() {
    write(SCS, 1 << 5); // main oscillator enable, 1-20 MHz range
    while read(SCS) & (1 << 6) == 0 {} // wait for OSCSTAT
    write(FLASHCFG, (read(FLASHCFG) & 0xFFF) | (4 << 12)); // 5 CPU clocks for 120 MHz
    write(PLL0CON, 0); // disconnect and disable before reconfiguring
    pll0_feed();
    write(CLKSRCSEL, 1); // PLL0 source: main oscillator
    write(PLL0CFG, 14); // M - 1 = 14, N - 1 = 0: FCCO = 2 × 15 × 12 MHz = 360 MHz
    pll0_feed();
    write(PLL0CON, 1);
    pll0_feed();
    write(CCLKCFG, 2); // CCLK = FCCO / 3
    while read(PLL0STAT) & (1 << 26) == 0 {} // PLOCK0
    write(PLL0CON, 0b11); // enable and connect
    pll0_feed();
}

/// The peripherals a board binary works with.
pub struct Board {
    /// The RS485 bus (UART1).
    pub bus: Uart,
    /// The auxiliary serial port (UART3): AX-12 bus on MF, XBee on IA.
    pub aux: Uart,
}

/// Brings up the clock, the time base and the UARTs.
pub fn init(syst: cortex_m::peripheral::SYST, bus_baud: u32, aux_baud: u32) -> Board {
    clock_init();
    crate::time::start(syst, CORE_CLOCK_HZ);
    modify(PCONP, |v| v | (1 << 4) | (1 << 25)); // power UART1 and UART3
                                                 // P0.0 TXD3, P0.1 RXD3 (function 2); P0.15 TXD1 (function 1).
    modify(PINSEL0, |v| {
        (v & !(0b1111 | (0b11 << 30))) | 0b1010 | (0b01 << 30)
    });
    // P0.16 RXD1 (function 1); P0.22 RTS1 (function 1) for the transceiver's DE.
    modify(PINSEL1, |v| {
        (v & !(0b11 | (0b11 << 12))) | 0b01 | (0b01 << 12)
    });
    modify(FIO0DIR, |v| v & !0xF0); // address switches are inputs
                                    // SAFETY: clocks and pins of UART1 and UART3 are enabled above; each is taken once.
    let board = unsafe {
        Board {
            bus: Uart16550::new(UART1_BASE, Divisor::for_baud(PCLK_HZ, bus_baud)),
            aux: Uart16550::new(UART3_BASE, Divisor::for_baud(PCLK_HZ, aux_baud)),
        }
    };
    // RS485 auto direction control on RTS1, DE active high.
    write(U1RS485CTRL, (1 << 4) | (1 << 5));
    board
}

impl Board {
    /// Reads the four address switches (closed = low) on P0.4..P0.7.
    pub fn read_straps(&mut self, _kind: BoardKind) -> Straps {
        Straps {
            address_switches: ((!read(FIO0PIN) >> 4) & 0xF) as u8,
            jumpers: 0,
        }
    }
}

impl Board {
    /// The MF board's encoder counters (QEI and capture inputs) and motor duties (MCPWM),
    /// set up on the first call (see `drive.rs` for the pins). Call it once.
    pub fn drive_io(&self) -> (EncoderInputs, MotorOutputs) {
        drive::init()
    }

    /// Splits the board into bus UART, aux UART and the PWM outputs.
    pub fn into_parts(self) -> (Uart, Uart, Pwm) {
        (self.bus, self.aux, Pwm::new())
    }
}

/// PWM1: six single-edge outputs sharing one 20 ms period, counting in 0.1 µs.
pub struct Pwm {
    _private: (),
}

impl Pwm {
    fn new() -> Self {
        modify(PCONP, |v| v | (1 << 6)); // power PWM1
        modify(PINSEL4, |v| (v & !0xFFF) | 0x555); // P2.0..P2.5: PWM1.1..PWM1.6
        write(PWM1 + 0x0C, (PCLK_HZ / 10_000_000) - 1); // PR: 10 MHz timer clock
        write(PWM1 + 0x18, 200_000); // MR0: 20 ms period
        write(PWM1 + 0x14, 1 << 1); // MCR: reset on MR0
        write(PWM1 + 0x4C, 0x3F << 9); // PCR: enable PWM1.1..6 outputs, single edge
        write(PWM1 + 0x50, 1); // LER: latch MR0
        write(PWM1 + 0x04, (1 << 0) | (1 << 3)); // TCR: counter and PWM enable
        Pwm { _private: () }
    }

    /// Sets all six pulse widths (0.1 µs units = timer ticks, 0 = off); they take effect at
    /// the next period.
    pub fn set_all(&mut self, pulses: &[u16; io_link::PWM_CHANNELS]) {
        const MR: [usize; 6] = [0x1C, 0x20, 0x24, 0x40, 0x44, 0x48];
        for (offset, &pulse) in MR.iter().zip(pulses) {
            write(PWM1 + offset, u32::from(pulse));
        }
        write(PWM1 + 0x50, 0x7E); // LER: latch MR1..MR6
    }
}

pub use crate::probe::exit;

/// Sleeps until an interrupt has been taken (`wfi`).
#[inline(always)]
pub fn wait_for_interrupt() {
    cortex_m::asm::wfi();
}

/// Sleeps (`wfi`) unless `busy()` holds, checked with interrupts masked so that an interrupt
/// taken after the check still wakes the sleep (a pending interrupt ends a `wfi` even while
/// PRIMASK masks it; it is taken once this returns).
#[inline(always)]
pub fn sleep_unless(busy: impl FnOnce() -> bool) {
    cortex_m::interrupt::free(|_| {
        if !busy() {
            cortex_m::asm::wfi();
        }
    });
}
