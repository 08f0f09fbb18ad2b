//! probe-rs flash algorithm for the NXP LPC17xx with 512 KB of flash (LPC1769, LPC1768): the
//! IAP ROM erases and programs; 16 sectors of 4 KB, then 14 of 32 KB; 1 KB pages.
//!
//! `Init` runs the core from the 4 MHz internal RC oscillator (PLL0 disconnected and off,
//! CCLK divider 1), whatever clock the firmware had set, so the IAP calls get the CCLK they
//! need (4000 kHz) without the host knowing it. The boot ROM's vector-table checksum is
//! written into the page at address 0 (`lpc_iap::program_page`).
#![no_std]
#![no_main]

use flash_algorithm::{ErrorCode, FlashAlgorithm, Function};
use lpc_iap::{read, write};

/// CCLK while the algorithm runs: the internal RC oscillator, in kHz.
const CCLK_KHZ: u32 = 4_000;
const FLASH_SIZE: u32 = 512 * 1024;
/// The 4 KB sectors 0..=15 cover the first 64 KB; 32 KB sectors 16..=29 the rest.
const SMALL_SECTORS_END: u32 = 0x1_0000;
const LAST_SECTOR: u32 = 29;

// System control block (UM10360 ch. 4).
const PLL0CON: u32 = 0x400F_C080;
const PLL0STAT: u32 = 0x400F_C088;
const PLL0FEED: u32 = 0x400F_C08C;
const CCLKCFG: u32 = 0x400F_C104;
const CLKSRCSEL: u32 = 0x400F_C10C;
const PLLC0_STAT: u32 = 1 << 25;
const PLLE0_STAT: u32 = 1 << 24;

struct Algorithm;

flash_algorithm::algorithm!(Algorithm, {
    device_name: "lpc17xx_512",
    device_type: DeviceType::Onchip,
    flash_address: 0x0,
    flash_size: 0x80000,
    page_size: 0x400,
    empty_value: 0xFF,
    program_time_out: 1000,
    erase_time_out: 3000,
    sectors: [{
        size: 0x1000,
        address: 0x0,
    }, {
        size: 0x8000,
        address: 0x10000,
    }]
});

/// The sector holding `address`.
fn sector(address: u32) -> u32 {
    if address < SMALL_SECTORS_END {
        address / 0x1000
    } else {
        16 + (address - SMALL_SECTORS_END) / 0x8000
    }
}

fn status(code: u32) -> Result<(), ErrorCode> {
    match ErrorCode::new(code) {
        None => Ok(()),
        Some(error) => Err(error),
    }
}

fn feed_pll0() {
    // SAFETY: the PLL0 feed sequence of the LPC17xx.
    unsafe {
        write(PLL0FEED, 0xAA);
        write(PLL0FEED, 0x55);
    }
}

/// Runs the core from the IRC at 4 MHz (UM10360 4.5.13: disconnect, then disable PLL0).
fn clock_from_irc() {
    // SAFETY: LPC17xx system control registers, written in the documented order.
    unsafe {
        if read(PLL0STAT) & PLLC0_STAT != 0 {
            write(PLL0CON, 1); // enabled, disconnected
            feed_pll0();
        }
        if read(PLL0STAT) & PLLE0_STAT != 0 {
            write(PLL0CON, 0); // disabled
            feed_pll0();
        }
        write(CCLKCFG, 0); // CCLK = PLL0 input / 1 (PLL0 bypassed)
        write(CLKSRCSEL, 0); // internal RC oscillator
    }
}

impl FlashAlgorithm for Algorithm {
    fn new(_address: u32, _clock: u32, _function: Function) -> Result<Self, ErrorCode> {
        // SAFETY: the IAP ROM must not be interrupted by handlers living in flash.
        unsafe { core::arch::asm!("cpsid i") };
        clock_from_irc();
        Ok(Self)
    }

    fn erase_all(&mut self) -> Result<(), ErrorCode> {
        // SAFETY: every sector of this chip, from RAM, interrupts off (Init).
        status(unsafe { lpc_iap::erase(0, LAST_SECTOR, CCLK_KHZ) })
    }

    fn erase_sector(&mut self, address: u32) -> Result<(), ErrorCode> {
        if address >= FLASH_SIZE {
            return status(lpc_iap::INVALID_SECTOR);
        }
        let s = sector(address);
        // SAFETY: a sector of this chip, from RAM, interrupts off (Init).
        status(unsafe { lpc_iap::erase(s, s, CCLK_KHZ) })
    }

    fn program_page(&mut self, address: u32, data: &[u8]) -> Result<(), ErrorCode> {
        if address >= FLASH_SIZE {
            return status(lpc_iap::INVALID_SECTOR);
        }
        // SAFETY: a page inside one sector of this chip, from RAM, interrupts off (Init).
        status(unsafe { lpc_iap::program_page(sector(address), address, data, CCLK_KHZ) })
    }
}
