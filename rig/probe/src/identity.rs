//! Which chip answers on the probe. First the core's CPUID register: both our chips are
//! Cortex-M3 (CPUID part number 0xC23), so that refuses a probe wired to another kind of core
//! (a Cortex-M0/M4/M33 board) but cannot tell an LPC1769 from an LPC1347. Then the silicon's
//! part ID, which the boot ROM answers ([`crate::iap::read_part_id`]): it names the part.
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

/// The NXP parts of both families, by the part ID their boot ROM answers (UM10360 Table 603,
/// LPC175x/6x; UM10375 and UM10524 Tables 329 and 358, LPC13xx), to name what a probe found.
const PARTS: &[(u32, &str)] = &[
    (0x2611_3F37, "LPC1769"),
    (0x2601_3F37, "LPC1768"),
    (0x2601_2837, "LPC1767"),
    (0x2601_3F33, "LPC1766"),
    (0x2601_3733, "LPC1765"),
    (0x2601_1922, "LPC1764"),
    (0x2601_2033, "LPC1763"),
    (0x2511_3737, "LPC1759"),
    (0x2501_3F37, "LPC1758"),
    (0x2501_1723, "LPC1756"),
    (0x2501_1722, "LPC1754"),
    (0x2500_1121, "LPC1752"),
    (0x2500_1118, "LPC1751"),
    (0x2500_1110, "LPC1751"),
    (0x0802_0543, "LPC1347"),
    (0x0801_8542, "LPC1346"),
    (0x2801_0541, "LPC1345"),
    (0x1A02_0525, "LPC1317"),
    (0x1A01_8524, "LPC1316"),
    (0x3A01_0523, "LPC1315"),
    (0x3D00_002B, "LPC1343"),
    (0x3000_002B, "LPC1343"),
    (0x3D01_402B, "LPC1342"),
    (0x2C40_102B, "LPC1313"),
    (0x1830_102B, "LPC1313"),
    (0x2C42_502B, "LPC1311"),
    (0x1816_902B, "LPC1311"),
];

/// The part ID `chip`'s boot ROM answers (its row of the table).
pub fn part_id(chip: Chip) -> u32 {
    PARTS
        .iter()
        .find(|(_, name)| *name == chip.name())
        .map(|(id, _)| *id)
        .expect("every chip of ours is in the table")
}

/// The part a part ID names, for messages: `LPC1768 (part ID 0x26013f37)`, or
/// `unknown part (part ID ...)`.
pub fn part_name(part_id: u32) -> String {
    match PARTS.iter().find(|(id, _)| *id == part_id) {
        Some((_, name)) => format!("{name} (part ID {part_id:#010x})"),
        None => format!("unknown part (part ID {part_id:#010x})"),
    }
}

/// Refuses silicon that is not `chip` (an LPC1768 is not an LPC1769: the images run the
/// LPC1769's 120 MHz clock).
pub fn check_part(chip: Chip, found: u32) -> Result<(), ProbeError> {
    if found == part_id(chip) {
        Ok(())
    } else {
        Err(ProbeError::WrongPart {
            expected: chip,
            found: part_name(found),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn each_chip_is_its_own_part_and_not_the_other() {
        for chip in Chip::ALL {
            check_part(chip, part_id(chip)).unwrap();
            assert!(part_name(part_id(chip)).starts_with(chip.name()));
        }
        let err = check_part(Chip::Lpc1769, part_id(Chip::Lpc1347)).unwrap_err();
        assert!(
            err.to_string().contains("LPC1347 (part ID 0x08020543)"),
            "{err}"
        );
        let err = check_part(Chip::Lpc1769, 0x2601_3F37).unwrap_err();
        assert!(err.to_string().contains("LPC1768"), "{err}");
        assert!(part_name(0x1234_5678).starts_with("unknown part"));
        assert_eq!(
            part_id(Chip::Lpc1769),
            0x2611_3F37,
            "UM10360 Table 603's LPC1769"
        );
    }
}
