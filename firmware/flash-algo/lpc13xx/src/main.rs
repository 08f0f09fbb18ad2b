//! probe-rs flash algorithm for the NXP LPC13xx with 64 KB of flash (LPC1347): the IAP ROM
//! erases and programs; 16 sectors of 4 KB; 1 KB pages.
//!
//! `Init` runs the core from the 12 MHz internal RC oscillator (powered, selected as main
//! clock, AHB divider 1), whatever clock the firmware had set, so the IAP calls get the CCLK
//! they need (12000 kHz) without the host knowing it. The boot ROM's vector-table checksum is
//! written into the page at address 0 (`lpc_iap::program_page`).
#![no_std]
#![no_main]

use flash_algorithm::{ErrorCode, FlashAlgorithm, Function};
use lpc_iap::{read, write};

/// CCLK while the algorithm runs: the internal RC oscillator, in kHz.
const CCLK_KHZ: u32 = 12_000;
const FLASH_SIZE: u32 = 64 * 1024;
const SECTOR_SIZE: u32 = 0x1000;
const LAST_SECTOR: u32 = 15;

// System configuration block (UM10524 ch. 3).
const MAINCLKSEL: u32 = 0x4004_8070;
const MAINCLKUEN: u32 = 0x4004_8074;
const SYSAHBCLKDIV: u32 = 0x4004_8078;
const PDRUNCFG: u32 = 0x4004_8238;
const IRCOUT_PD: u32 = 1 << 0;
const IRC_PD: u32 = 1 << 1;

struct Algorithm;

flash_algorithm::algorithm!(Algorithm, {
    device_name: "lpc13xx_64",
    device_type: DeviceType::Onchip,
    flash_address: 0x0,
    flash_size: 0x10000,
    page_size: 0x400,
    empty_value: 0xFF,
    program_time_out: 1000,
    erase_time_out: 3000,
    sectors: [{
        size: 0x1000,
        address: 0x0,
    }]
});

fn status(code: u32) -> Result<(), ErrorCode> {
    match ErrorCode::new(code) {
        None => Ok(()),
        Some(error) => Err(error),
    }
}

/// Runs the core from the IRC at 12 MHz (UM10524 3.5.11: select, then toggle MAINCLKUEN).
fn clock_from_irc() {
    // SAFETY: LPC1347 system configuration registers, written in the documented order.
    unsafe {
        write(PDRUNCFG, read(PDRUNCFG) & !(IRCOUT_PD | IRC_PD));
        write(MAINCLKSEL, 0); // IRC oscillator
        write(MAINCLKUEN, 0);
        write(MAINCLKUEN, 1);
        write(SYSAHBCLKDIV, 1);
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
        let s = address / SECTOR_SIZE;
        // SAFETY: a sector of this chip, from RAM, interrupts off (Init).
        status(unsafe { lpc_iap::erase(s, s, CCLK_KHZ) })
    }

    fn program_page(&mut self, address: u32, data: &[u8]) -> Result<(), ErrorCode> {
        if address >= FLASH_SIZE {
            return status(lpc_iap::INVALID_SECTOR);
        }
        // SAFETY: a page inside one sector of this chip, from RAM, interrupts off (Init).
        status(unsafe { lpc_iap::program_page(address / SECTOR_SIZE, address, data, CCLK_KHZ) })
    }
}
