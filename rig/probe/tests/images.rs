//! The checks before flashing (issue 11, item 6) on the images the project builds: each LPC
//! image passes for its own chip and board and no other; the QEMU images, an image without
//! identity, a host binary, a non-ELF and an image linked outside the flash are refused.
mod support;

use std::path::Path;

use rig_probe::{
    Board, Chip, Elf, ElfError, FlashImage, ImageError, MemoryLayout, CHECKSUM_OFFSET,
};

fn check(path: &Path, chip: Chip, board: Option<Board>) -> Result<FlashImage, ImageError> {
    let elf = Elf::read(path).unwrap();
    FlashImage::check(&elf, chip, board, &MemoryLayout::of(chip).unwrap())
}

fn words(bytes: &[u8]) -> Vec<u32> {
    bytes
        .chunks_exact(4)
        .map(|w| u32::from_le_bytes(w.try_into().unwrap()))
        .collect()
}

#[test]
fn each_lpc_image_passes_for_its_chip_and_board_with_a_valid_vector_table_checksum() {
    for board in Board::ALL {
        let path = support::lpc_image(board.arg());
        let elf = Elf::read(&path).unwrap();
        let id = elf.board_id().expect("the bsp writes RIG_BOARD_ID");
        assert_eq!(
            (id.chip.as_str(), id.board.as_str()),
            (board.chip().name(), board.id_name())
        );
        let image = check(&path, board.chip(), Some(board)).unwrap();
        assert_eq!(image.chip(), board.chip());
        // The boot ROM starts the image only if words 0..=7 sum to zero.
        let vectors = &image.segments()[0];
        assert_eq!(vectors.address, 0);
        let sum = words(&vectors.data[..32])
            .into_iter()
            .fold(0u32, u32::wrapping_add);
        assert_eq!(sum, 0, "{board}: vector table checksum");
        // Nothing else changed: every other byte is the ELF's.
        let original = &elf.segments()[0].data;
        assert_ne!(
            original[CHECKSUM_OFFSET..CHECKSUM_OFFSET + 4],
            vectors.data[CHECKSUM_OFFSET..CHECKSUM_OFFSET + 4]
        );
        assert_eq!(original[..CHECKSUM_OFFSET], vectors.data[..CHECKSUM_OFFSET]);
        assert_eq!(
            original[CHECKSUM_OFFSET + 4..],
            vectors.data[CHECKSUM_OFFSET + 4..]
        );
        assert_eq!(image.segments()[1..], elf.segments()[1..]);
    }
}

#[test]
fn an_image_for_the_other_chip_is_refused_naming_both() {
    let err = check(&support::lpc_image("mf"), Chip::Lpc1347, None).unwrap_err();
    assert!(
        matches!(&err, ImageError::WrongChip { found, expected: Chip::Lpc1347, .. } if found == "LPC1769"),
        "{err:?}"
    );
    let message = err.to_string();
    assert!(
        message.contains("LPC1769") && message.contains("--chip lpc1769"),
        "{message}"
    );
    let err = check(&support::lpc_image("power"), Chip::Lpc1769, None).unwrap_err();
    assert!(
        matches!(&err, ImageError::WrongChip { found, .. } if found == "LPC1347"),
        "{err:?}"
    );
}

#[test]
fn an_image_for_another_board_is_refused() {
    let err = check(&support::lpc_image("mf"), Chip::Lpc1769, Some(Board::Ia)).unwrap_err();
    assert!(
        matches!(&err, ImageError::WrongBoard { found, expected: Board::Ia, .. } if found == "MF"),
        "{err:?}"
    );
    assert!(err.to_string().contains("release/ia"), "{err}");
    let err = check(
        &support::lpc_image("power"),
        Chip::Lpc1769,
        Some(Board::Power),
    )
    .unwrap_err();
    assert!(
        matches!(
            err,
            ImageError::BoardNotOnChip {
                board: Board::Power,
                chip: Chip::Lpc1769
            }
        ),
        "{err:?}"
    );
}

#[test]
fn the_qemu_images_are_refused_for_both_lpc_chips() {
    for board in ["mf", "ia", "power"] {
        for chip in Chip::ALL {
            let err = check(&support::qemu_image(board), chip, None).unwrap_err();
            assert!(
                matches!(&err, ImageError::WrongChip { found, .. } if found.contains("QEMU")),
                "{board} on {chip}: {err:?}"
            );
        }
    }
}

#[test]
fn an_image_without_identity_a_host_binary_and_a_non_elf_are_refused() {
    // The flash algorithm: an ARM ELF, but no board image.
    let err = check(
        &support::algo(Chip::Lpc1769.algorithm()),
        Chip::Lpc1769,
        None,
    )
    .unwrap_err();
    assert!(matches!(err, ImageError::NoBoardId { .. }), "{err:?}");
    // This test binary: a 64-bit x86 ELF.
    let err = Elf::read(&std::env::current_exe().unwrap()).unwrap_err();
    assert!(matches!(err, ElfError::NotArm32 { .. }), "{err:?}");
    assert!(err.to_string().contains("thumbv7m-none-eabi"), "{err}");
    // A text file.
    let dir = tempfile::tempdir().unwrap();
    let text = dir.path().join("notes.txt");
    std::fs::write(&text, "not an image\n").unwrap();
    assert!(matches!(
        Elf::read(&text).unwrap_err(),
        ElfError::Parse { .. }
    ));
    assert!(matches!(
        Elf::read(&dir.path().join("missing")).unwrap_err(),
        ElfError::Read { .. }
    ));
}

/// The MF image with its first loadable segment moved to `address` (program header patched).
fn mf_loaded_at(address: u32) -> Elf {
    let path = support::lpc_image("mf");
    let mut bytes = std::fs::read(&path).unwrap();
    let u32_at = |b: &[u8], at: usize| u32::from_le_bytes(b[at..at + 4].try_into().unwrap());
    let phoff = u32_at(&bytes, 0x1C) as usize;
    let phentsize = u16::from_le_bytes([bytes[0x2A], bytes[0x2B]]) as usize;
    let phnum = u16::from_le_bytes([bytes[0x2C], bytes[0x2D]]) as usize;
    let first_load = (0..phnum)
        .map(|i| phoff + i * phentsize)
        .find(|&ph| u32_at(&bytes, ph) == 1 && u32_at(&bytes, ph + 16) > 0)
        .unwrap();
    bytes[first_load + 12..first_load + 16].copy_from_slice(&address.to_le_bytes());
    Elf::parse(&path, bytes).unwrap()
}

#[test]
fn a_segment_outside_the_chips_flash_is_refused() {
    let layout = MemoryLayout::of(Chip::Lpc1769).unwrap();
    // Past the LPC1769's 512 KB.
    let err = FlashImage::check(&mf_loaded_at(0x8_0000), Chip::Lpc1769, None, &layout).unwrap_err();
    assert!(
        matches!(&err, ImageError::OutsideFlash { range, .. } if range.start == 0x8_0000),
        "{err:?}"
    );
    // In RAM: an image linked to run from RAM is no flash image.
    let err =
        FlashImage::check(&mf_loaded_at(0x1000_0000), Chip::Lpc1769, None, &layout).unwrap_err();
    assert!(matches!(err, ImageError::OutsideFlash { .. }), "{err:?}");
    // Still in flash, but not at 0: no vector table for the boot ROM.
    let err = FlashImage::check(&mf_loaded_at(0x2_0000), Chip::Lpc1769, None, &layout).unwrap_err();
    assert!(matches!(err, ImageError::NoVectorTable { .. }), "{err:?}");
}

#[test]
fn the_lpc_images_carry_the_rtt_control_block_in_ram_and_the_qemu_images_none() {
    for board in Board::ALL {
        let elf = Elf::read(&support::lpc_image(board.arg())).unwrap();
        let address = elf.rtt_control_block().expect("defmt-rtt's _SEGGER_RTT");
        let layout = MemoryLayout::of(board.chip()).unwrap();
        assert!(
            layout.in_ram(&(address..address + 24)),
            "{board}: {address:#x}"
        );
        let qemu = Elf::read(&support::qemu_image(board.arg())).unwrap();
        assert_eq!(
            qemu.rtt_control_block(),
            None,
            "{board}: QEMU logs over semihosting"
        );
    }
}
