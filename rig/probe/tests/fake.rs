//! Flashing, reset/halt and defmt over RTT through the fake probe, behind the trait the real
//! one implements, with the images the project builds.
mod support;

use object::{Object, ObjectSymbol};
use rig_probe::{
    defmt_log, fake::Call, flash_and_run, Board, BoardProbe, Chip, Elf, FakeProbe, FlashImage,
    FlashProgress, MemoryLayout, Phase, ProbeError,
};

fn image(board: Board) -> (Elf, FlashImage) {
    let elf = Elf::read(&support::lpc_image(board.arg())).unwrap();
    let layout = MemoryLayout::of(board.chip()).unwrap();
    let image = FlashImage::check(&elf, board.chip(), Some(board), &layout).unwrap();
    (elf, image)
}

/// Records progress events.
#[derive(Default)]
struct Recorder {
    started: Vec<(Phase, Option<u64>)>,
    done: Vec<(Phase, u64)>,
    finished: Vec<Phase>,
}

impl FlashProgress for Recorder {
    fn start(&mut self, phase: Phase, total: Option<u64>) {
        self.started.push((phase, total));
        self.done.push((phase, 0));
    }
    fn advance(&mut self, phase: Phase, bytes: u64) {
        let entry = self.done.iter_mut().rfind(|(p, _)| *p == phase).unwrap();
        entry.1 += bytes;
    }
    fn finish(&mut self, phase: Phase) {
        self.finished.push(phase);
    }
}

#[test]
fn flashing_writes_every_segment_byte_for_byte_then_runs_the_board() {
    for board in Board::ALL {
        let (_, image) = image(board);
        let mut fake = FakeProbe::new(board.chip()).unwrap();
        let mut progress = Recorder::default();
        let report = flash_and_run(&mut fake, &image, &mut progress).unwrap();
        for segment in image.segments() {
            assert_eq!(
                fake.read_flash(segment.address, segment.data.len()),
                segment.data,
                "{board}: segment at {:#x}",
                segment.address
            );
        }
        // The boot ROM's criterion holds on what is now in flash.
        let sum = fake
            .read_flash(0, 32)
            .chunks_exact(4)
            .map(|w| u32::from_le_bytes(w.try_into().unwrap()))
            .fold(0u32, u32::wrapping_add);
        assert_eq!(sum, 0, "{board}");
        // Nothing past the image's pages was written.
        let end = image
            .segments()
            .iter()
            .map(|s| s.range().end)
            .max()
            .unwrap();
        let last_written = *fake.flash_map().keys().next_back().unwrap();
        assert!(last_written < end, "{board}: {last_written:#x} >= {end:#x}");
        assert_eq!(fake.calls(), [Call::PartId, Call::Flash, Call::ResetAndRun]);
        assert_eq!(report.bytes, image.len());
        // 4 KB sectors at the start of both chips; 1 KB pages.
        assert_eq!(
            report.sectors_erased as u64,
            end.div_ceil(0x1000),
            "{board}"
        );
        assert_eq!(
            progress.started.iter().map(|(p, _)| *p).collect::<Vec<_>>(),
            [Phase::Erase, Phase::Program]
        );
        assert_eq!(progress.finished, [Phase::Erase, Phase::Program]);
        for ((phase, total), (_, done)) in progress.started.iter().zip(&progress.done) {
            assert_eq!(Some(*done), *total, "{board}: {phase:?} progress adds up");
        }
        assert_eq!(progress.done[1].1, report.pages_programmed as u64 * 0x400);
    }
}

#[test]
fn reflashing_erases_what_the_previous_image_left_in_its_sectors() {
    let (_, ia) = image(Board::Ia);
    let (_, mf) = image(Board::Mf);
    let mut fake = FakeProbe::new(Chip::Lpc1769).unwrap();
    flash_and_run(&mut fake, &ia, &mut rig_probe::NoProgress).unwrap();
    flash_and_run(&mut fake, &mf, &mut rig_probe::NoProgress).unwrap();
    let mf_end = mf.segments().iter().map(|s| s.range().end).max().unwrap();
    let mf_sectors_end = mf_end.next_multiple_of(0x1000);
    // Inside the MF's sectors only the MF's bytes remain (0xFF past its end).
    assert!(fake
        .read_flash(mf_end, (mf_sectors_end - mf_end) as usize)
        .iter()
        .all(|&b| b == 0xFF));
    for segment in mf.segments() {
        assert_eq!(
            fake.read_flash(segment.address, segment.data.len()),
            segment.data
        );
    }
}

#[test]
fn a_probe_on_another_kind_of_core_is_refused_before_anything_is_written() {
    let (_, image) = image(Board::Mf);
    // A Cortex-M0 (CPUID part 0xC20) answers.
    let mut fake = FakeProbe::new(Chip::Lpc1769)
        .unwrap()
        .with_cpuid(0x410C_C200);
    let err = flash_and_run(&mut fake, &image, &mut rig_probe::NoProgress).unwrap_err();
    assert!(
        matches!(&err, ProbeError::WrongChip { expected: Chip::Lpc1769, found } if found.contains("Cortex-M0")),
        "{err:?}"
    );
    assert!(
        err.to_string().contains("connect it to the LPC1769 board"),
        "{err}"
    );
    assert!(fake.flash_map().is_empty());
    assert!(fake.calls().is_empty());
}

#[test]
fn an_image_checked_for_one_chip_is_refused_by_a_probe_attached_as_the_other() {
    let (_, image) = image(Board::Mf);
    let mut fake = FakeProbe::new(Chip::Lpc1347).unwrap();
    let err = flash_and_run(&mut fake, &image, &mut rig_probe::NoProgress).unwrap_err();
    assert!(
        matches!(
            err,
            ProbeError::ImageForOtherChip {
                image: Chip::Lpc1769,
                probe: Chip::Lpc1347
            }
        ),
        "{err:?}"
    );
    assert!(fake.flash_map().is_empty());
}

#[test]
fn reset_and_halt_reach_the_probe_in_order() {
    let mut fake = FakeProbe::new(Chip::Lpc1347).unwrap();
    let probe: &mut dyn BoardProbe = &mut fake;
    probe.halt().unwrap();
    probe.reset().unwrap();
    probe.reset_and_run().unwrap();
    assert_eq!(fake.calls(), [Call::Halt, Call::Reset, Call::ResetAndRun]);
}

/// The defmt index (the symbol's address in `.defmt`) of the format string `data` in `elf`.
fn defmt_index(elf: &Elf, data: &str) -> u16 {
    let file = object::File::parse(elf.bytes()).unwrap();
    let needle = format!("\"data\":\"{data}\"");
    let sym = file
        .symbols()
        .find(|s| s.name().is_ok_and(|n| n.contains(&needle)))
        .unwrap_or_else(|| panic!("no defmt string {data}"));
    sym.address() as u16
}

/// One defmt-rtt frame: index, timestamp (`bsp`: u64 µs), a u32 argument; rzCOBS, 0-terminated.
fn frame(index: u16, timestamp_us: u64, arg: u32) -> Vec<u8> {
    let mut raw = index.to_le_bytes().to_vec();
    raw.extend(timestamp_us.to_le_bytes());
    raw.extend(arg.to_le_bytes());
    let mut out = rzcobs::encode(&raw);
    out.push(0);
    out
}

#[test]
fn defmt_over_rtt_decodes_from_the_images_control_block_in_pieces() {
    let (elf, _) = image(Board::Mf);
    let alive = defmt_index(&elf, "alive uptime_ms={=u32}");
    let mut stream = frame(alive, 1_000_000, 1000);
    stream.extend([0x55, 0x13, 0x00]); // noise between frames: resynchronised on the 0
    stream.extend(frame(alive, 2_000_000, 2000));
    // 5-byte reads: frames arrive split across reads.
    let mut fake = FakeProbe::new(Chip::Lpc1769)
        .unwrap()
        .with_rtt(stream.clone(), 5);
    let mut lines = Vec::new();
    let stats =
        defmt_log::stream(&mut fake, &elf, |l| lines.push(l.clone()), || true, true).unwrap();
    assert_eq!(fake.rtt_control_block(), elf.rtt_control_block());
    let messages: Vec<&str> = lines.iter().map(|l| l.message.as_str()).collect();
    assert_eq!(
        messages,
        [
            "alive uptime_ms=1000",
            "2 bytes that are not a defmt frame",
            "alive uptime_ms=2000"
        ]
    );
    assert_eq!(lines[0].level, Some(defmt_log::LogLevel::Info));
    assert_eq!(lines[0].guest_us, Some(1_000_000));
    assert_eq!(lines[2].guest_us, Some(2_000_000));
    assert_eq!(stats.bytes, stream.len());
    assert_eq!(stats.frames, 2);
    assert_eq!(stats.malformed, 1);
}

#[test]
fn rtt_on_an_image_without_a_control_block_is_refused_naming_the_cause() {
    let qemu = Elf::read(&support::qemu_image("mf")).unwrap();
    let mut fake = FakeProbe::new(Chip::Lpc1769).unwrap();
    let err = defmt_log::stream(&mut fake, &qemu, |_| {}, || true, true).unwrap_err();
    assert!(err.to_string().contains("_SEGGER_RTT"), "{err}");
    assert!(fake.calls().is_empty());
    // And reading before attaching is an error, not silence.
    let mut buf = [0u8; 8];
    assert!(matches!(
        fake.rtt_read(&mut buf),
        Err(ProbeError::RttNotAttached)
    ));
}
