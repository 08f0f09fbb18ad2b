//! The boot ROM's "valid user code" criterion, shared by the LPC17xx and LPC13xx: the words
//! 0..=7 of the vector table at address 0 sum to zero, the reserved vector 7 (offset 0x1C)
//! holding the two's complement of the sum of words 0..=6. Without it the ROM stays in ISP
//! mode instead of starting the image. The algorithm writes it into the page at address 0
//! before programming it (the rig also writes it into the image it hands probe-rs, so a
//! verify reads back what was sent).

/// Offset of the checksum word in the vector table.
pub const OFFSET: usize = 0x1C;

/// Sets word 7 of `page` (the first page of flash, at least 32 bytes) so that words 0..=7
/// sum to zero; a shorter page is left as it is.
pub fn patch(page: &mut [u8]) {
    if page.len() < OFFSET + 4 {
        return;
    }
    let mut sum = 0u32;
    for word in page[..OFFSET].chunks_exact(4) {
        sum = sum.wrapping_add(u32::from_le_bytes([word[0], word[1], word[2], word[3]]));
    }
    page[OFFSET..OFFSET + 4].copy_from_slice(&sum.wrapping_neg().to_le_bytes());
}
