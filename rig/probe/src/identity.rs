//! Which chip answers on the probe, as far as the core says: its CPUID register. Both our
//! chips are Cortex-M3 (CPUID part number 0xC23), so this refuses a probe wired to another
//! kind of core (a Cortex-M0/M4/M33 board) but cannot tell an LPC1769 from an LPC1347; the
//! flash algorithm's IAP calls then fail on the wrong one (the LPC17xx sector numbers past 15
//! do not exist on an LPC1347).
use crate::{error::ProbeError, Chip};

/// ARM Ltd as CPUID implementer.
const ARM: u32 = 0x41;
/// Cortex-M3 as CPUID part number.
const CORTEX_M3: u32 = 0xC23;

/// The core a CPUID names, for messages.
pub fn core_name(cpuid: u32) -> String {
    let implementer = cpuid >> 24;
    let part = (cpuid >> 4) & 0xFFF;
    let name = match (implementer, part) {
        (ARM, 0xC20) => "Cortex-M0",
        (ARM, 0xC60) => "Cortex-M0+",
        (ARM, 0xC21) => "Cortex-M1",
        (ARM, CORTEX_M3) => "Cortex-M3",
        (ARM, 0xC24) => "Cortex-M4",
        (ARM, 0xC27) => "Cortex-M7",
        (ARM, 0xD20) => "Cortex-M23",
        (ARM, 0xD21) => "Cortex-M33",
        _ => "unknown core",
    };
    format!("{name} (CPUID {cpuid:#010x})")
}

/// Refuses a core that cannot be `chip` (both our chips are Cortex-M3).
pub fn check_core(chip: Chip, cpuid: u32) -> Result<(), ProbeError> {
    if cpuid >> 24 == ARM && (cpuid >> 4) & 0xFFF == CORTEX_M3 {
        Ok(())
    } else {
        Err(ProbeError::WrongChip {
            expected: chip,
            found: core_name(cpuid),
        })
    }
}
