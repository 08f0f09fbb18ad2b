//! Board-support layer: everything that touches registers, one chip per cargo feature
//! (as embassy does). The board binaries see the same API whichever chip is selected:
//!
//! - [`pac`]: the device crate for RTIC's `#[app(device = bsp::pac)]`. Its UART interrupts
//!   are named by role, the same on every chip: `BUS_UART` (RS485), `AUX_UART` (AX-12 bus or
//!   XBee) and `INPUTS` (the power board's input pins: under QEMU the I/O link's UART, which
//!   carries them; on the LPC1347 the e-stop's pin interrupt), so one app binds one name
//!   everywhere;
//! - [`init`]: clocks, the time base and the UARTs, returning a [`Board`];
//! - [`Board::read_straps`]: the board's address switches and jumpers;
//! - [`time::now_us`]: microseconds since reset (defmt timestamps, latency events);
//! - [`wait_for_interrupt`]: idle until an interrupt was taken (`wfi`; under QEMU a polling
//!   loop unless the rig said its clock follows a sleep), and `sleep_unless` for a loop with
//!   work of its own (the IA's);
//! - `Board::drive_io` (QEMU, LPC1769): the MF board's encoder counters and motor duties,
//!   behind the [`drive`] traits;
//! - `Board::ia_io` (QEMU, LPC1769): the IA board's panel (jack, colour, strategy
//!   potentiometer, jumper, buttons), its beacon and its LEDs, behind the [`panel`] traits;
//! - `Board::power_io` (QEMU, LPC1347): the power board's e-stop, battery ADC, MOSFET and
//!   alarm, behind the [`power`] traits;
//! - [`exit`]: end the run (semihosting under QEMU, a breakpoint on real boards);
//! - [`board_id!`]: the image's chip and board, in flash under `RIG_BOARD_ID`, which the rig
//!   checks before it flashes an image;
//! - `insn_count` (feature `insn-count`, QEMU only): SysTick instruction counting for the
//!   Cortex-M3 benches.
//!
//! | feature   | chip                    | runs here | logs over        |
//! |-----------|-------------------------|-----------|------------------|
//! | `qemu`    | lm3s6965 (lm3s6965evb)  | yes       | semihosting      |
//! | `lpc1769` | LPC1769 (IA, MF boards) | no        | RTT (debug probe)|
//! | `lpc1347` | LPC1347 (power board)   | no        | RTT (debug probe)|
#![no_std]

#[macro_use]
mod device_table;
pub mod board_id;
pub mod time;

#[cfg(any(feature = "lpc1769", feature = "lpc1347"))]
mod probe;
#[cfg(any(feature = "lpc1769", feature = "lpc1347"))]
mod uart16550;

#[cfg(feature = "insn-count")]
pub mod insn_count;
#[cfg(feature = "qemu")]
mod qemu;
#[cfg(feature = "qemu")]
pub use qemu::*;

#[cfg(feature = "lpc1769")]
mod lpc1769;
#[cfg(feature = "lpc1769")]
pub use lpc1769::*;

#[cfg(feature = "lpc1347")]
mod lpc1347;
#[cfg(feature = "lpc1347")]
pub use lpc1347::*;

pub use io_link::{BoardKind, FromBoard, Straps, PWM_CHANNELS};

#[cfg(any(feature = "qemu", feature = "lpc1769"))]
pub mod drive;
#[cfg(any(feature = "qemu", feature = "lpc1769"))]
pub use drive::{Encoders, Motors};

#[cfg(any(feature = "qemu", feature = "lpc1769"))]
pub mod panel;
#[cfg(any(feature = "qemu", feature = "lpc1769"))]
pub use panel::{Leds, PanelInput, PanelInputs};

#[cfg(any(feature = "qemu", feature = "lpc1347"))]
pub mod power;
#[cfg(any(feature = "qemu", feature = "lpc1347"))]
pub use power::{PowerInput, PowerInputs, PowerSwitch};

mod split;
pub use split::{split, UartRx, UartTx};

defmt::timestamp!("{=u64:us}", time::now_us());

/// The firmware version, from the board crate's Cargo manifest.
#[macro_export]
macro_rules! firmware_version {
    () => {
        env!("CARGO_PKG_VERSION")
    };
}

/// Sleeps between interrupts, logging `alive` once a second so a run shows the board is up.
pub fn idle_with_heartbeat() -> ! {
    let mut last = time::now_ms();
    loop {
        let now = time::now_ms();
        if now.wrapping_sub(last) >= 1000 {
            last = now;
            defmt::info!("alive uptime_ms={=u32}", now);
        }
        wait_for_interrupt();
    }
}
