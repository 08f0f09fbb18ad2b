//! A halted Cortex-M3 with an NXP boot ROM, as the part-ID call ([`crate::iap`]) sees it:
//! memory as words, the registers the call sets, and on resume the ROM's answer as UM10360
//! §32.8 describes it, with the ROM's demands checked (Thumb state, a stack of 128 bytes in
//! SRAM clear of the top 32 bytes the ROM keeps, a return address with the Thumb bit).
use std::collections::{BTreeMap, HashMap};
use std::ops::Range;
use std::time::Duration;

use crate::{
    error::ProbeError,
    iap::{HaltedCore, Reg, CMD_SUCCESS, IAP_ENTRY, READ_PART_ID, XPSR_THUMB},
};

/// IAP status "INVALID_COMMAND".
const INVALID_COMMAND: u32 = 1;
/// Stack the ROM may use.
const ROM_STACK: u32 = 128;
/// SRAM the ROM keeps at the top.
const ROM_RAM: u32 = 32;
/// Where a core that ran away is found when halted by request.
const RAN_AWAY: u32 = 0xFFFF_FFFE;

/// A fake core; see the module docs.
pub struct FakeCore {
    memory: BTreeMap<u32, u32>,
    regs: HashMap<Reg, u32>,
    rom_part_id: Option<u32>,
    ram: Range<u32>,
    iap_calls: usize,
}

impl FakeCore {
    /// A core whose boot ROM answers `rom_part_id` (`None`: no NXP boot ROM at the IAP entry),
    /// with on-chip SRAM `ram` (the block at 0x1000_0000).
    pub fn new(rom_part_id: Option<u32>, ram: Range<u32>) -> Self {
        Self {
            memory: BTreeMap::new(),
            regs: HashMap::new(),
            rom_part_id,
            ram,
            iap_calls: 0,
        }
    }

    /// How many IAP calls the ROM answered.
    pub fn iap_calls(&self) -> usize {
        self.iap_calls
    }

    fn reg(&self, reg: Reg) -> u32 {
        self.regs.get(&reg).copied().unwrap_or(0)
    }

    fn halfword(&self, address: u32) -> u32 {
        let word = self.memory.get(&(address & !3)).copied().unwrap_or(0);
        if address & 2 == 0 {
            word & 0xFFFF
        } else {
            word >> 16
        }
    }

    /// Whether the ROM can run: its stack and the tables lie in SRAM, clear of each other and of
    /// the ROM's own top 32 bytes.
    fn rom_can_run(&self) -> bool {
        let sp = self.reg(Reg::Sp);
        let stack = sp.wrapping_sub(ROM_STACK)..sp;
        let usable = self.ram.start..self.ram.end - ROM_RAM;
        let inside = |r: &Range<u32>| r.start >= usable.start && r.end <= usable.end;
        let apart = |a: &Range<u32>, b: &Range<u32>| a.end <= b.start || b.end <= a.start;
        let table = |at: u32| at..at + 20;
        let (command, result) = (table(self.reg(Reg::R0)), table(self.reg(Reg::R1)));
        sp.is_multiple_of(8)
            && inside(&stack)
            && inside(&command)
            && inside(&result)
            && apart(&stack, &command)
            && apart(&stack, &result)
    }
}

impl HaltedCore for FakeCore {
    fn read_word(&mut self, address: u32) -> Result<u32, ProbeError> {
        Ok(self.memory.get(&address).copied().unwrap_or(0))
    }

    fn write_word(&mut self, address: u32, value: u32) -> Result<(), ProbeError> {
        self.memory.insert(address, value);
        Ok(())
    }

    fn read_reg(&mut self, reg: Reg) -> Result<u32, ProbeError> {
        Ok(self.reg(reg))
    }

    fn write_reg(&mut self, reg: Reg, value: u32) -> Result<(), ProbeError> {
        self.regs.insert(reg, value);
        Ok(())
    }

    fn run_until_halted(&mut self, _timeout: Duration) -> Result<bool, ProbeError> {
        let at_rom = self.reg(Reg::Pc) == IAP_ENTRY & !1 && self.reg(Reg::Xpsr) & XPSR_THUMB != 0;
        let Some(part_id) = self.rom_part_id.filter(|_| at_rom && self.rom_can_run()) else {
            self.regs.insert(Reg::Pc, RAN_AWAY);
            return Ok(false);
        };
        let (command, result) = (self.reg(Reg::R0), self.reg(Reg::R1));
        let answer = if self.memory.get(&command) == Some(&READ_PART_ID) {
            [CMD_SUCCESS, part_id]
        } else {
            [INVALID_COMMAND, 0]
        };
        self.memory.insert(result, answer[0]);
        self.memory.insert(result + 4, answer[1]);
        self.iap_calls += 1;
        let lr = self.reg(Reg::Lr);
        if lr & 1 == 0 {
            // A return to ARM state: a usage fault, then a lockup.
            self.regs.insert(Reg::Pc, RAN_AWAY);
            return Ok(false);
        }
        let back = lr & !1;
        self.regs.insert(Reg::Pc, back);
        Ok(self.halfword(back) & 0xFF00 == 0xBE00)
    }
}
