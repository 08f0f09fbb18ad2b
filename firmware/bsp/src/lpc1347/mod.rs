//! NXP LPC1347 (Cortex-M3, 72 MHz, 64 KB flash, 12 KB RAM): the power board.
//!
//! Builds here; runs only on a real board. Assumed wiring: the USART (PIO0_18 RXD,
//! PIO0_19 TXD) drives the RS485 transceiver, DE on PIO0_17 (RTS) by the USART's hardware
//! RS485 direction control. The power board has no auxiliary port; `aux` is absent.
//!
//! Logs go over RTT (defmt-rtt) to the debug probe. The power pins: `power.rs`.
mod power;

pub use power::{PowerOutputPins, PowerPins};

use crate::uart16550::{Divisor, Uart16550};
use core::ptr::{read_volatile, write_volatile};
use io_link::{BoardKind, Straps};

/// The minimal device table RTIC needs (interrupts numbered as in UM10524 table 61), the
/// USART named by role: `BUS_UART`.
pub mod pac {
    device_table!(prio_bits: 3, vectors: [
        INPUTS, PIN_INT1, PIN_INT2, PIN_INT3, PIN_INT4, PIN_INT5, PIN_INT6, PIN_INT7, GINT0,
        GINT1, _, _, _, _, RIT, _, SSP1, I2C, CT16B0, CT16B1, CT32B0, CT32B1, SSP0, BUS_UART,
        USB_IRQ, USB_FIQ, ADC, WWDT, BOD, FLASH, _, _, USB_WAKEUP,
    ]);
}

pub use crate::uart16550::Uart16550 as Uart;

/// The chip this layer drives, as logged at boot.
pub const CHIP: &str = "LPC1347";

/// Core clock after `init`: 12 MHz crystal × system PLL (M = 6, P = 2) = 72 MHz.
pub const CORE_CLOCK_HZ: u32 = 72_000_000;

const SYSCON: usize = 0x4004_8000;
const SYSPLLCTRL: usize = SYSCON + 0x008;
const SYSPLLSTAT: usize = SYSCON + 0x00C;
const SYSPLLCLKSEL: usize = SYSCON + 0x040;
const SYSPLLCLKUEN: usize = SYSCON + 0x044;
const MAINCLKSEL: usize = SYSCON + 0x070;
const MAINCLKUEN: usize = SYSCON + 0x074;
const SYSAHBCLKDIV: usize = SYSCON + 0x078;
const SYSAHBCLKCTRL: usize = SYSCON + 0x080;
const UARTCLKDIV: usize = SYSCON + 0x098;
const PDRUNCFG: usize = SYSCON + 0x238;
const FLASHCFG: usize = 0x4003_C010;
const IOCON_PIO0_17: usize = 0x4004_4044;
const IOCON_PIO0_18: usize = 0x4004_4048;
const IOCON_PIO0_19: usize = 0x4004_404C;
const USART_BASE: usize = 0x4000_8000;
const RS485CTRL: usize = USART_BASE + 0x4C;

fn write(addr: usize, value: u32) {
    // SAFETY: only called with the LPC1347 system-control, IOCON and USART registers above
    // and the GPIO, pin-interrupt and ADC registers of `power.rs`.
    unsafe { write_volatile(addr as *mut u32, value) }
}

fn read(addr: usize) -> u32 {
    // SAFETY: as for `write`.
    unsafe { read_volatile(addr as *const u32) }
}

fn update(uen: usize) {
    write(uen, 0);
    write(uen, 1);
}

/// Switches the core from the 12 MHz IRC to 72 MHz from the crystal (UM10524 §3.11).
fn clock_init() {
    write(PDRUNCFG, read(PDRUNCFG) & !(1 << 5)); // power the system oscillator
    for _ in 0..2000 {
        cortex_m::asm::nop(); // oscillator start-up, ~500 µs at 12 MHz
    }
    write(FLASHCFG, (read(FLASHCFG) & !0b11) | 0b10); // 3 system clocks for 72 MHz
    write(SYSPLLCLKSEL, 1); // PLL input: system oscillator
    update(SYSPLLCLKUEN);
    write(SYSPLLCTRL, 5 | (1 << 5)); // M - 1 = 5, P = 2 (PSEL = 1): FCCO = 288 MHz
    write(PDRUNCFG, read(PDRUNCFG) & !(1 << 7)); // power the PLL
    while read(SYSPLLSTAT) & 1 == 0 {}
    write(SYSAHBCLKDIV, 1);
    write(MAINCLKSEL, 3); // main clock: PLL output
    update(MAINCLKUEN);
}

/// The peripherals a board binary works with.
pub struct Board {
    /// The RS485 bus (USART).
    pub bus: Uart,
}

/// Brings up the clock, the time base and the USART. `_aux_baud` is ignored: no aux port.
pub fn init(syst: cortex_m::peripheral::SYST, bus_baud: u32, _aux_baud: u32) -> Board {
    clock_init();
    crate::time::start(syst, CORE_CLOCK_HZ);
    write(SYSAHBCLKCTRL, read(SYSAHBCLKCTRL) | (1 << 12) | (1 << 16)); // USART, IOCON
    write(IOCON_PIO0_17, 0b001); // RTS
    write(IOCON_PIO0_18, 0b001); // RXD
    write(IOCON_PIO0_19, 0b001); // TXD
    write(UARTCLKDIV, 1);
    // SAFETY: the USART's clock and pins are enabled above; it is taken once.
    let board = unsafe {
        Board {
            bus: Uart16550::new(USART_BASE, Divisor::for_baud(CORE_CLOCK_HZ, bus_baud)),
        }
    };
    write(RS485CTRL, (1 << 4) | (1 << 5)); // auto direction on RTS, active high
    board
}

impl Board {
    /// The power board has no straps: its bus address is fixed.
    pub fn read_straps(&mut self, _kind: BoardKind) -> Straps {
        Straps::default()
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
