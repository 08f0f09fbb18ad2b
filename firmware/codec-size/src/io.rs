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

/// The compiler's memory routines (`memcpy` and `memset` to zero, at each alignment), through
/// copies and clears of run-time lengths. Every board that carries the codecs links them
/// anyway (the MF board moves and clears its own state with them): they are the board's
/// runtime, not the codec's. Both images call this, so its own code cancels out and the
/// routines are counted in neither.
#[inline(never)]
pub fn runtime() {
    let n = usize::from(rx() & 7);
    let (mut s8, mut d8) = ([0u64; 8], [0u64; 8]);
    let (mut s4, mut d4) = ([0u32; 8], [0u32; 8]);
    // Bytes from offset 1: unaligned.
    let (mut s1, mut d1) = ([0u8; 9], [0u8; 9]);
    for i in 0..8 {
        s8[i] = rx().into();
        s4[i] = rx().into();
        s1[i + 1] = rx();
    }
    d8[..n].copy_from_slice(&s8[..n]);
    d4[..n].copy_from_slice(&s4[..n]);
    d1[1..=n].copy_from_slice(&s1[1..=n]);
    s8[..n].fill(0);
    s1[1..=n].fill(0);
    let i = usize::from(rx() & 7);
    tx(d8[i] as u32 + d4[i] + u32::from(d1[i]) + s8[i] as u32 + u32::from(s1[i]));
}
