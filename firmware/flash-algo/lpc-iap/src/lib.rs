//! The NXP LPC17xx/LPC13xx in-application programming (IAP) ROM routines, as the flash
//! algorithms call them (UM10360 ch. 32 for the LPC176x, UM10524 ch. 20 for the LPC1347):
//! one entry point in the boot ROM, `0x1FFF_1FF1` (Thumb) on both families, taking a command
//! block and a result block of words.
//!
//! The ROM uses the top 32 bytes of the on-chip SRAM and up to 128 bytes of the caller's
//! stack; probe-rs places the algorithm, its page buffers and its stack from the bottom of the
//! SRAM up (see the target descriptions in `rig/probe/targets/`), far below that.
#![no_std]

pub mod checksum;

/// The IAP entry point in the boot ROM (Thumb bit set), the same on LPC17xx and LPC13xx.
pub const IAP_ENTRY: u32 = 0x1FFF_1FF1;

/// IAP command codes.
pub mod command {
    /// Prepare sector(s) for write operation: start sector, end sector.
    pub const PREPARE: u32 = 50;
    /// Copy RAM to flash: destination, source, byte count, CCLK in kHz.
    pub const COPY_RAM_TO_FLASH: u32 = 51;
    /// Erase sector(s): start sector, end sector, CCLK in kHz.
    pub const ERASE: u32 = 52;
}

/// `CMD_SUCCESS`, the status word of a command that worked.
pub const CMD_SUCCESS: u32 = 0;

/// `INVALID_SECTOR`, also what the algorithms answer for an address past the flash.
pub const INVALID_SECTOR: u32 = 7;

/// Calls the IAP ROM with `command` (at most 5 words) and returns its status word
/// ([`CMD_SUCCESS`] or an error code, 1..=22 on these chips).
///
/// # Safety
/// Erases or writes flash: the caller passes sector numbers and addresses of this chip, runs
/// from RAM with interrupts disabled, and keeps the top 32 bytes of SRAM free.
pub unsafe fn call(command: &[u32]) -> u32 {
    let mut block = [0u32; 5];
    block[..command.len()].copy_from_slice(command);
    let mut result = [0u32; 5];
    // SAFETY: the boot ROM's IAP entry has the C signature `void iap(u32 *cmd, u32 *result)`.
    let iap: extern "C" fn(*const u32, *mut u32) = unsafe { core::mem::transmute(IAP_ENTRY) };
    iap(block.as_ptr(), result.as_mut_ptr());
    result[0]
}

/// Prepares, then erases, the sectors `first..=last`.
///
/// # Safety
/// See [`call`].
pub unsafe fn erase(first: u32, last: u32, cclk_khz: u32) -> u32 {
    let status = unsafe { call(&[command::PREPARE, first, last]) };
    if status != CMD_SUCCESS {
        return status;
    }
    unsafe { call(&[command::ERASE, first, last, cclk_khz]) }
}

/// Prepares `sector`, then copies `bytes` (256, 512, 1024 or 4096; word-aligned in RAM) to the
/// flash at `address` (a multiple of 256) inside it.
///
/// # Safety
/// See [`call`].
pub unsafe fn program(sector: u32, address: u32, bytes: &[u8], cclk_khz: u32) -> u32 {
    let status = unsafe { call(&[command::PREPARE, sector, sector]) };
    if status != CMD_SUCCESS {
        return status;
    }
    unsafe {
        call(&[
            command::COPY_RAM_TO_FLASH,
            address,
            bytes.as_ptr() as u32,
            bytes.len() as u32,
            cclk_khz,
        ])
    }
}

/// Reads a memory-mapped register.
///
/// # Safety
/// `address` is a register of this chip.
pub unsafe fn read(address: u32) -> u32 {
    unsafe { core::ptr::read_volatile(address as *const u32) }
}

/// Writes a memory-mapped register.
///
/// # Safety
/// `address` is a register of this chip and `value` is valid for it.
pub unsafe fn write(address: u32, value: u32) {
    unsafe { core::ptr::write_volatile(address as *mut u32, value) }
}

/// Bytes per call to Copy RAM to flash in [`program_page`]: the smallest size the ROM takes.
pub const CHUNK: usize = 256;

/// Programs one page of `bytes` (a multiple of [`CHUNK`]) at `address` in `sector`, in
/// [`CHUNK`]-byte or larger calls. The page at address 0 gets the vector-table checksum
/// ([`checksum::patch`]): its first chunk is copied to the stack, patched, and programmed
/// from there, so the host's page buffer is never written.
///
/// # Safety
/// See [`call`].
pub unsafe fn program_page(sector: u32, address: u32, bytes: &[u8], cclk_khz: u32) -> u32 {
    if address != 0 || bytes.len() < CHUNK {
        return unsafe { program(sector, address, bytes, cclk_khz) };
    }
    // Word-aligned: the ROM copies from a word boundary.
    #[repr(align(4))]
    struct Chunk([u8; CHUNK]);
    let mut first = Chunk([0; CHUNK]);
    first.0.copy_from_slice(&bytes[..CHUNK]);
    checksum::patch(&mut first.0);
    let status = unsafe { program(sector, address, &first.0, cclk_khz) };
    if status != CMD_SUCCESS {
        return status;
    }
    // The rest of the page in sizes the ROM takes (256, 512, 1024, 4096).
    let mut at = CHUNK;
    while at < bytes.len() {
        let left = bytes.len() - at;
        let n = [4096, 1024, 512, 256]
            .into_iter()
            .find(|&n| n <= left && at & (n - 1) == 0) // n is a power of two
            .unwrap_or(CHUNK);
        let status = unsafe { program(sector, address + at as u32, &bytes[at..at + n], cclk_khz) };
        if status != CMD_SUCCESS {
            return status;
        }
        at += n;
    }
    CMD_SUCCESS
}
