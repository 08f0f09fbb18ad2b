//! Reads a flash algorithm ELF built with the `flash-algorithm` crate (as probe-rs's
//! target-gen does): the code of section `PrgCode`, the entry points `Init`, `UnInit`,
//! `EraseSector`, `ProgramPage`, `EraseChip` as offsets into it, and the flash geometry of the
//! `FlashDevice` record (CMSIS-Pack `FlashDevice` layout) in section `DeviceData`.
use object::{Object, ObjectSection, ObjectSymbol};
use probe_rs::config::{FlashProperties, RawFlashAlgorithm, SectorDescription};

/// What is wrong with a flash algorithm ELF.
#[derive(Debug, thiserror::Error)]
pub enum AlgoError {
    /// Not an ELF object.
    #[error("the flash algorithm is not an ELF file ({source}); build it with `just flash-algos`")]
    Parse {
        #[source]
        source: object::Error,
    },
    /// A section the flash-algorithm crate's linker script makes is missing.
    #[error("the flash algorithm has no section {0}: was it linked with the flash-algorithm crate's memory.x (`just flash-algos`)?")]
    NoSection(&'static str),
    /// An entry point is missing.
    #[error(
        "the flash algorithm has no symbol {0} (the flash_algorithm::algorithm! macro defines it)"
    )]
    NoSymbol(&'static str),
    /// An entry point lies outside `PrgCode`.
    #[error("the flash algorithm's {name} at {address:#010x} lies outside PrgCode")]
    OutsideCode { name: &'static str, address: u64 },
    /// The `FlashDevice` record is cut short.
    #[error("the flash algorithm's FlashDevice record is cut short ({0} bytes)")]
    ShortDevice(usize),
    /// A section's bytes cannot be read.
    #[error("the flash algorithm's section {name} cannot be read: {source}")]
    Section {
        name: &'static str,
        #[source]
        source: object::Error,
    },
}

/// Byte offsets in the CMSIS `FlashDevice` struct (`#[repr(C)]`, little-endian).
mod device {
    pub const DEV_ADDR: usize = 132;
    pub const DEV_SIZE: usize = 136;
    pub const PAGE_SIZE: usize = 140;
    pub const EMPTY: usize = 148;
    pub const PROGRAM_TIMEOUT: usize = 152;
    pub const ERASE_TIMEOUT: usize = 156;
    pub const SECTORS: usize = 160;
    pub const END: u32 = 0xFFFF_FFFF;
}

/// The algorithms' stack, in bytes.
pub const STACK_SIZE: u32 = 1024;

/// The algorithm in the ELF `bytes`, named `name`, at the fixed load address it was linked
/// for (the start of `PrgCode`).
pub fn extract(bytes: &[u8], name: &str) -> Result<RawFlashAlgorithm, AlgoError> {
    let file = object::File::parse(bytes).map_err(|source| AlgoError::Parse { source })?;
    let code = file
        .section_by_name("PrgCode")
        .ok_or(AlgoError::NoSection("PrgCode"))?;
    let code_start = code.address();
    let code_range = code_start..code_start + code.size();
    let instructions = code
        .data()
        .map_err(|source| AlgoError::Section {
            name: "PrgCode",
            source,
        })?
        .to_vec();
    let device = file
        .section_by_name("DeviceData")
        .ok_or(AlgoError::NoSection("DeviceData"))?;
    let device = device.data().map_err(|source| AlgoError::Section {
        name: "DeviceData",
        source,
    })?;

    let entry = |name: &'static str| -> Result<u64, AlgoError> {
        let sym = file
            .symbols()
            .find(|s| s.name() == Ok(name))
            .ok_or(AlgoError::NoSymbol(name))?;
        // Thumb functions have bit 0 set in their symbol; probe-rs sets it itself.
        let address = sym.address() & !1;
        if !code_range.contains(&address) {
            return Err(AlgoError::OutsideCode { name, address });
        }
        Ok(address - code_start)
    };

    let word = |at: usize| -> Result<u32, AlgoError> {
        device
            .get(at..at + 4)
            .map(|b| u32::from_le_bytes([b[0], b[1], b[2], b[3]]))
            .ok_or(AlgoError::ShortDevice(device.len()))
    };
    let mut sectors = Vec::new();
    let mut at = device::SECTORS;
    loop {
        let (size, address) = (word(at)?, word(at + 4)?);
        if size == device::END && address == device::END {
            break;
        }
        sectors.push(SectorDescription {
            size: size.into(),
            address: address.into(),
        });
        at += 8;
    }
    let flash_start = u64::from(word(device::DEV_ADDR)?);
    let flash_properties = FlashProperties {
        address_range: flash_start..flash_start + u64::from(word(device::DEV_SIZE)?),
        page_size: word(device::PAGE_SIZE)?,
        erased_byte_value: *device
            .get(device::EMPTY)
            .ok_or(AlgoError::ShortDevice(device.len()))?,
        program_page_timeout: word(device::PROGRAM_TIMEOUT)?,
        erase_sector_timeout: word(device::ERASE_TIMEOUT)?,
        sectors,
    };

    Ok(RawFlashAlgorithm {
        name: name.to_string(),
        description: format!("{name}: IAP ROM flash algorithm (firmware/flash-algo)"),
        default: true,
        data_section_offset: instructions.len() as u64,
        instructions,
        load_address: Some(code_start),
        pc_init: Some(entry("Init")?),
        pc_uninit: Some(entry("UnInit")?),
        pc_program_page: entry("ProgramPage")?,
        pc_erase_sector: entry("EraseSector")?,
        pc_erase_all: Some(entry("EraseChip")?),
        flash_properties,
        // A 256-byte chunk of the page at 0 is copied to the stack (vector-table checksum),
        // and the IAP ROM takes up to 128 bytes of it: more than probe-rs's default 512.
        stack_size: Some(STACK_SIZE),
        big_endian: !file.is_little_endian(),
        ..RawFlashAlgorithm::default()
    })
}
