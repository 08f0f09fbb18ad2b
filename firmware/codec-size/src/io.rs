//! Bytes in and results out through volatile accesses, so the optimiser keeps every codec
//! path a board takes (the images are measured, never run).

/// One received byte (the lm3s6965 UART0 data register; any address would do).
#[inline(always)]
pub fn rx() -> u8 {
    // SAFETY: a volatile read of a device register; the image is never run.
    unsafe { core::ptr::read_volatile(0x4000_C000 as *const u8) }
}

/// A result.
#[inline(always)]
pub fn tx(v: u32) {
    // SAFETY: a volatile write of a device register; the image is never run.
    unsafe { core::ptr::write_volatile(0x4000_D000 as *mut u32, v) }
}
