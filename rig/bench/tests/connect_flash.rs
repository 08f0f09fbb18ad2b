//! `rig run --bench` flashes the boards that say `flash = true` through their probe before the
//! run, with the image checked against the board's chip first: here through the same trait
//! the real probe-rs backend implements, on a fake probe, with a pty as the board's adapter.
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};

use rig_bench::bench_file::BenchFile;
use rig_bench::connect::{connect_with, ConnectError};
use rig_probe::fake::Call;
use rig_probe::{BoardProbe, Chip, FakeProbe, FlashImage, FlashProgress, FlashReport, ProbeError};
use rig_scenario::Scenario;
use serialport::SerialPort;

fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn lpc_dir() -> PathBuf {
    repo().join("firmware/target/lpc/thumbv7m-none-eabi/release")
}

/// A fake probe the test keeps a handle on.
struct Shared(Arc<Mutex<FakeProbe>>);

impl BoardProbe for Shared {
    fn chip(&self) -> Chip {
        self.0.lock().unwrap().chip()
    }
    fn cpuid(&mut self) -> Result<u32, ProbeError> {
        self.0.lock().unwrap().cpuid()
    }
    fn flash(
        &mut self,
        image: &FlashImage,
        progress: &mut dyn FlashProgress,
    ) -> Result<FlashReport, ProbeError> {
        self.0.lock().unwrap().flash(image, progress)
    }
    fn reset(&mut self) -> Result<(), ProbeError> {
        self.0.lock().unwrap().reset()
    }
    fn halt(&mut self) -> Result<(), ProbeError> {
        self.0.lock().unwrap().halt()
    }
    fn reset_and_run(&mut self) -> Result<(), ProbeError> {
        self.0.lock().unwrap().reset_and_run()
    }
    fn rtt_attach(&mut self, control_block: u64) -> Result<(), ProbeError> {
        self.0.lock().unwrap().rtt_attach(control_block)
    }
    fn rtt_read(&mut self, buf: &mut [u8]) -> Result<usize, ProbeError> {
        self.0.lock().unwrap().rtt_read(buf)
    }
}

fn one_board_spec() -> Scenario {
    Scenario::parse(
        "name = \"t\"\nduration_ms = 10\n[bus]\nbaud = 1_000_000\n[[node]]\nkind = \"emulated-ia\"\nname = \"ia\"\npoll = [1]\n[[node]]\nkind = \"qemu\"\nname = \"mf1\"\nfirmware = \"mf\"\naddress = 1\n",
        Path::new("t.toml"),
    )
    .unwrap()
}

/// Connects `mf1` on a pty with `extra` in its bench entry, the fake probe on `chip`.
fn connect_mf1(
    extra: &str,
    chip: Chip,
) -> (Result<(), ConnectError>, Arc<Mutex<FakeProbe>>, usize) {
    let (_far, slave) = serialport::TTYPort::pair().unwrap();
    let port = slave.name().unwrap();
    drop(slave);
    let bench = BenchFile::parse(
        &format!("[board.mf1]\nport = \"{port}\"\nflash = true\n{extra}"),
        Path::new("bench.toml"),
    )
    .unwrap();
    let fake = Arc::new(Mutex::new(FakeProbe::new(chip).unwrap()));
    let mut opened = 0;
    let handle = fake.clone();
    let result = connect_with(
        &one_board_spec(),
        &bench,
        &repo().join("firmware/target/thumbv7m-none-eabi/release"),
        &lpc_dir(),
        &mut |_selector, _chip| {
            opened += 1;
            Ok(Box::new(Shared(handle.clone())) as Box<dyn BoardProbe>)
        },
    )
    .map(|_| ());
    (result, fake, opened)
}

#[test]
fn the_board_is_flashed_with_its_checked_image_and_left_running() {
    let image = lpc_dir().join("mf");
    assert!(image.exists(), "build it: just firmware-lpc");
    let (result, fake, opened) = connect_mf1("", Chip::Lpc1769);
    result.unwrap();
    assert_eq!(opened, 1);
    let fake = fake.lock().unwrap();
    assert!(fake.calls().contains(&Call::Flash), "{:?}", fake.calls());
    assert_eq!(
        fake.calls().last(),
        Some(&Call::ResetAndRun),
        "{:?}",
        fake.calls()
    );
    // The vector table is in flash, with the checksum the boot ROM wants at 0x1C.
    let words: Vec<u32> = fake
        .read_flash(0, 32)
        .chunks(4)
        .map(|w| u32::from_le_bytes(w.try_into().unwrap()))
        .collect();
    assert_eq!(words.iter().fold(0u32, |a, w| a.wrapping_add(*w)), 0);
}

#[test]
fn an_image_for_another_board_or_chip_is_refused_before_any_probe_opens() {
    for (elf, why) in [
        (lpc_dir().join("power"), "power"),
        (
            repo().join("firmware/target/thumbv7m-none-eabi/release/mf"),
            "QEMU",
        ),
    ] {
        let (result, fake, opened) =
            connect_mf1(&format!("elf = \"{}\"\n", elf.display()), Chip::Lpc1769);
        let e = result.unwrap_err().to_string();
        assert!(e.starts_with("board mf1: flashing "), "{why}: {e}");
        assert_eq!(opened, 0, "{why}: no probe opened");
        assert!(
            fake.lock().unwrap().flash_map().is_empty(),
            "{why}: nothing written"
        );
    }
}

#[test]
fn a_probe_on_the_wrong_chip_is_refused_and_nothing_is_written() {
    let (result, fake, opened) = connect_mf1("", Chip::Lpc1347);
    let e = result.unwrap_err().to_string();
    assert_eq!(opened, 1);
    assert!(e.contains("board mf1: flashing"), "{e}");
    assert!(fake.lock().unwrap().flash_map().is_empty(), "{e}");
}
