//! The boot ROM's "read part identification number" (IAP command 54), called through the
//! debug probe on a halted core: the one way to tell the silicon behind a probe apart, since
//! an LPC1769 and an LPC1347 are both a Cortex-M3 to the debug port.
//!
//! Both families keep the IAP entry at `0x1FFF_1FF1` (Thumb), take the command table's address
//! in r0 and the result table's in r1, use at most 128 bytes of the caller's stack and the top
//! 32 bytes of on-chip SRAM (UM10360 §32.8, LPC17xx; UM10524 §21.14, LPC13xx). The call is the
//! debugger's version of `iap_entry(command, result)`: the tables and a `bkpt` the ROM returns
//! to are written at the bottom of the SRAM both chips have at `0x1000_0000` (8 KB on the
//! LPC1347, the smaller), the registers set, the core resumed until it halts on the `bkpt`.
//!
//! [`HaltedCore`] is what the call needs of a core; the real probe implements it over
//! probe-rs, [`crate::fake::FakeCore`] emulates a core with the ROM for tests.
use std::time::Duration;

use crate::error::ProbeError;

/// A core register the call sets (numbered as the Cortex-M debug register selector, DCRSR).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Reg {
    /// r0: the command table.
    R0,
    /// r1: the result table.
    R1,
    /// The (main) stack pointer.
    Sp,
    /// The link register: where the ROM returns.
    Lr,
    /// The program counter.
    Pc,
    /// The program status register (its T bit: Thumb state).
    Xpsr,
}

impl Reg {
    /// The register's DCRSR selector.
    pub fn selector(self) -> u16 {
        match self {
            Reg::R0 => 0,
            Reg::R1 => 1,
            Reg::Sp => 13,
            Reg::Lr => 14,
            Reg::Pc => 15,
            Reg::Xpsr => 16,
        }
    }
}

/// What the IAP call needs of a halted core.
pub trait HaltedCore {
    /// Reads a 32-bit word of memory.
    fn read_word(&mut self, address: u32) -> Result<u32, ProbeError>;
    /// Writes a 32-bit word of memory.
    fn write_word(&mut self, address: u32, value: u32) -> Result<(), ProbeError>;
    /// Reads a core register.
    fn read_reg(&mut self, reg: Reg) -> Result<u32, ProbeError>;
    /// Writes a core register.
    fn write_reg(&mut self, reg: Reg, value: u32) -> Result<(), ProbeError>;
    /// Resumes the core and waits until it halts; `false` when it did not within `timeout`
    /// (it is then halted by request, so its registers can be read).
    fn run_until_halted(&mut self, timeout: Duration) -> Result<bool, ProbeError>;
}

/// The IAP entry point (Thumb) on both families.
pub const IAP_ENTRY: u32 = 0x1FFF_1FF1;
/// IAP "read part identification number".
pub const READ_PART_ID: u32 = 54;
/// IAP status "CMD_SUCCESS".
pub const CMD_SUCCESS: u32 = 0;
/// Where the call's scratch starts: the bottom of the SRAM both chips have.
pub const SCRATCH: u32 = 0x1000_0000;
/// A `bkpt #0` (twice) the ROM returns to.
pub const BKPT_AT: u32 = SCRATCH;
/// The command table (5 words).
pub const COMMAND_AT: u32 = SCRATCH + 0x20;
/// The result table (5 words).
pub const RESULT_AT: u32 = SCRATCH + 0x40;
/// The stack the ROM runs on: 4 KB up, well below the 32 bytes the ROM keeps at the top of
/// the LPC1347's 8 KB, and above the tables by far more than the 128 bytes it may use.
pub const STACK_TOP: u32 = SCRATCH + 0x1000;
/// `bkpt #0; bkpt #0`.
pub const BKPT: u32 = 0xBE00_BE00;
/// xPSR with only the T (Thumb) bit set.
pub const XPSR_THUMB: u32 = 1 << 24;
/// The MPU control register: an image's MPU regions must not fault the ROM.
pub const MPU_CTRL: u32 = 0xE000_ED94;
/// What the ROM may take to answer (it answers in microseconds).
pub const TIMEOUT: Duration = Duration::from_millis(100);

/// Calls the boot ROM's "read part identification number" on a halted core and returns the
/// part ID. The core is left halted with its registers and the scratch RAM changed: reset it
/// before it runs again.
pub fn read_part_id(core: &mut dyn HaltedCore) -> Result<u32, ProbeError> {
    core.write_word(MPU_CTRL, 0)?;
    core.write_word(BKPT_AT, BKPT)?;
    core.write_word(COMMAND_AT, READ_PART_ID)?;
    for i in 1..5 {
        core.write_word(COMMAND_AT + 4 * i, 0)?;
    }
    // Not a status the ROM answers, so a call that returns without writing is not a success.
    for i in 0..5 {
        core.write_word(RESULT_AT + 4 * i, u32::MAX)?;
    }
    core.write_reg(Reg::R0, COMMAND_AT)?;
    core.write_reg(Reg::R1, RESULT_AT)?;
    core.write_reg(Reg::Sp, STACK_TOP)?;
    core.write_reg(Reg::Lr, BKPT_AT | 1)?;
    core.write_reg(Reg::Pc, IAP_ENTRY & !1)?;
    core.write_reg(Reg::Xpsr, XPSR_THUMB)?;
    let halted = core.run_until_halted(TIMEOUT)?;
    let pc = core.read_reg(Reg::Pc)?;
    if !halted || pc != BKPT_AT {
        return Err(ProbeError::NoIapReturn { halted, pc });
    }
    let status = core.read_word(RESULT_AT)?;
    if status != CMD_SUCCESS {
        return Err(ProbeError::IapStatus { status });
    }
    core.read_word(RESULT_AT + 4)
}
