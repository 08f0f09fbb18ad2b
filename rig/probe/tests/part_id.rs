//! The silicon behind the probe, told apart by its boot ROM's part ID (IAP command 54), through
//! the fake core that emulates the ROM's calling convention: an LPC1769 image is not written
//! to an LPC1347 (or an LPC1768) that the probe reaches as the same Cortex-M3.
mod support;

use rig_probe::{
    fake::{Call, FakeCore},
    flash_and_run, iap, identity, Board, BoardProbe, Chip, Elf, FakeProbe, FlashImage,
    MemoryLayout, NoProgress, ProbeError,
};

fn image(board: Board) -> FlashImage {
    let elf = Elf::read(&support::lpc_image(board.arg())).unwrap();
    FlashImage::check(
        &elf,
        board.chip(),
        Some(board),
        &MemoryLayout::of(board.chip()).unwrap(),
    )
    .unwrap()
}

#[test]
fn each_chip_answers_its_part_id_and_is_flashed_after_the_check() {
    for board in [Board::Mf, Board::Power] {
        let chip = board.chip();
        let mut fake = FakeProbe::new(chip).unwrap();
        assert_eq!(fake.part_id().unwrap(), identity::part_id(chip));
        flash_and_run(&mut fake, &image(board), &mut NoProgress).unwrap();
        assert_eq!(
            fake.calls(),
            [Call::PartId, Call::PartId, Call::Flash, Call::ResetAndRun],
            "{board}"
        );
        assert_eq!(fake.core().iap_calls(), 2);
    }
}

#[test]
fn other_silicon_behind_a_probe_attached_as_the_chip_is_refused_before_anything_is_written() {
    for (chip, silicon, name) in [
        (Chip::Lpc1769, identity::part_id(Chip::Lpc1347), "LPC1347"),
        (Chip::Lpc1347, identity::part_id(Chip::Lpc1769), "LPC1769"),
        // Same die family, slower part: the images clock at 120 MHz.
        (Chip::Lpc1769, 0x2601_3F37, "LPC1768"),
    ] {
        let board = if chip == Chip::Lpc1769 {
            Board::Mf
        } else {
            Board::Power
        };
        let mut fake = FakeProbe::new(chip).unwrap().with_part_id(silicon);
        let err = flash_and_run(&mut fake, &image(board), &mut NoProgress).unwrap_err();
        assert!(
            matches!(&err, ProbeError::WrongPart { expected, found } if *expected == chip && found.starts_with(name)),
            "{err:?}"
        );
        let text = err.to_string();
        assert!(
            text.contains(&format!(
                "reaches an {name} (part ID {silicon:#010x}), not an {chip}"
            )),
            "{text}"
        );
        assert!(
            fake.flash_map().is_empty(),
            "{chip} on {name}: nothing written"
        );
        assert_eq!(fake.calls(), [Call::PartId]);
    }
}

#[test]
fn a_core_without_an_nxp_boot_rom_is_refused_naming_the_cause() {
    let mut fake = FakeProbe::new(Chip::Lpc1769).unwrap().without_boot_rom();
    let err = flash_and_run(&mut fake, &image(Board::Mf), &mut NoProgress).unwrap_err();
    assert!(
        matches!(err, ProbeError::NoIapReturn { halted: false, .. }),
        "{err:?}"
    );
    assert!(
        err.to_string().contains("not an NXP LPC17xx/LPC13xx"),
        "{err}"
    );
    assert!(fake.flash_map().is_empty());
}

#[test]
fn the_call_fits_the_smallest_sram_and_the_fake_would_notice_if_it_did_not() {
    // The LPC1347's 8 KB: the stack, the tables and the ROM's top 32 bytes apart.
    let mut core = FakeCore::new(Some(0x0802_0543), 0x1000_0000..0x1000_2000);
    assert_eq!(iap::read_part_id(&mut core).unwrap(), 0x0802_0543);
    // The call leaves the core on its breakpoint, having asked for command 54.
    use iap::HaltedCore;
    assert_eq!(core.read_reg(iap::Reg::Pc).unwrap(), iap::BKPT_AT);
    assert_eq!(core.read_word(iap::COMMAND_AT).unwrap(), iap::READ_PART_ID);
    // On 4 KB the stack would run into the ROM's own RAM: the fake ROM does not come back.
    let mut small = FakeCore::new(Some(0x0802_0543), 0x1000_0000..0x1000_1000);
    assert!(matches!(
        iap::read_part_id(&mut small),
        Err(ProbeError::NoIapReturn { .. })
    ));
    assert_eq!(small.iap_calls(), 0);
}

#[test]
fn identify_names_the_core_and_the_part() {
    let mut fake = FakeProbe::new(Chip::Lpc1347).unwrap();
    let id = rig_probe::identify(&mut fake).unwrap();
    assert_eq!(id.part_id, 0x0802_0543);
    assert_eq!(
        id.to_string(),
        "Cortex-M3 (CPUID 0x412fc230), LPC1347 (part ID 0x08020543)"
    );
}
