//! On the bench only: flashes a real board through a real probe and reads its boot line over
//! RTT. Not in nextest's default profile (no probe here, and it writes a board's flash): run it
//! with a board wired to a probe as
//!
//! ```sh
//! just firmware-lpc
//! RIG_BOARD=mf [RIG_PROBE=VID:PID[:SERIAL]] cargo nextest run -P hardware -p rig-probe
//! ```
use std::{path::Path, time::Instant};

use rig_probe::{
    defmt_log, flash_and_run, Board, BoardProbe, Elf, FlashImage, MemoryLayout, NoProgress,
    ProbeRsProbe, Selector,
};

#[test]
fn flash_a_bench_board_and_read_its_boot_line_over_rtt() {
    let board: Board = std::env::var("RIG_BOARD")
        .expect("RIG_BOARD=ia|mf|power names the board on the probe")
        .parse()
        .unwrap();
    let selector: Option<Selector> = std::env::var("RIG_PROBE").ok().map(|s| s.parse().unwrap());
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../firmware/target/lpc/thumbv7m-none-eabi/release")
        .join(board.arg());
    let elf = Elf::read(&path).unwrap();
    let chip = board.chip();
    let image =
        FlashImage::check(&elf, chip, Some(board), &MemoryLayout::of(chip).unwrap()).unwrap();
    let mut probe = ProbeRsProbe::open(selector.as_ref(), chip).unwrap();
    let report = flash_and_run(&mut probe, &image, &mut NoProgress).unwrap();
    assert_eq!(report.bytes, image.len());
    let started = Instant::now();
    let boot = std::cell::RefCell::new(None);
    defmt_log::stream(
        &mut probe,
        &elf,
        |line| {
            if line.message.starts_with("boot board=") {
                *boot.borrow_mut() = Some(line.message.clone());
            }
        },
        || boot.borrow().is_none() && started.elapsed().as_secs() < 5,
        false,
    )
    .unwrap();
    let boot = boot.into_inner().expect("a boot line within 5 s of reset");
    assert!(
        boot.contains(&format!("board={}", board.id_name())),
        "{boot}"
    );
    assert!(boot.contains(&format!("chip={}", chip.name())), "{boot}");
    probe.halt().unwrap();
}
