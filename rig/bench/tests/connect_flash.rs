//! `rig run --bench` flashes the boards that say `flash = true` through their probe before the
//! run, with the image checked against the board's chip first: here through the same trait
//! the real probe-rs backend implements, on a fake probe, with a pty as the board's adapter.
//! A flashed board's log is then read over RTT, and it must show the board booting.
mod support;

use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};

use rig_bench::bench_file::BenchFile;
use rig_bench::connect::{connect_with, ConnectError};
use rig_probe::fake::Call;
use rig_probe::{BoardProbe, Chip, FakeProbe, FlashImage, FlashProgress, FlashReport, ProbeError};
use rig_scenario::run::host::HostBoards;
use rig_scenario::Scenario;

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
    fn part_id(&mut self) -> Result<u32, ProbeError> {
        self.0.lock().unwrap().part_id()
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

/// Connects `mf1` on a pty with `extra` in its bench entry, the fake probe on `chip` (whose
/// RTT buffer holds the MF's boot line).
fn connect_mf1(
    extra: &str,
    chip: Chip,
) -> (Result<(), ConnectError>, Arc<Mutex<FakeProbe>>, usize) {
    let boot = support::defmt_frames::mf_boot_then_alive(&lpc_dir().join("mf"));
    connect_mf1_through(extra, FakeProbe::new(chip).unwrap().with_rtt(boot, 7))
        .map_first(|r| r.map(drop))
}

trait MapFirst<A, B, C> {
    fn map_first<D>(self, f: impl FnOnce(A) -> D) -> (D, B, C);
}

impl<A, B, C> MapFirst<A, B, C> for (A, B, C) {
    fn map_first<D>(self, f: impl FnOnce(A) -> D) -> (D, B, C) {
        (f(self.0), self.1, self.2)
    }
}

/// Connects `mf1` on a pty with `extra` in its bench entry, through `fake`.
fn connect_mf1_through(
    extra: &str,
    fake: FakeProbe,
) -> (
    Result<HostBoards, ConnectError>,
    Arc<Mutex<FakeProbe>>,
    usize,
) {
    connect_mf1_showing(extra, fake, &mut rig_bench::connect::Quiet::default())
}

/// [`connect_mf1_through`], showing what it does on `ui`.
fn connect_mf1_showing(
    extra: &str,
    fake: FakeProbe,
    ui: &mut dyn rig_bench::connect::ConnectUi,
) -> (
    Result<HostBoards, ConnectError>,
    Arc<Mutex<FakeProbe>>,
    usize,
) {
    let (_far, port) = support::pty();
    let bench = BenchFile::parse(
        &format!("[board.mf1]\nport = \"{port}\"\nflash = true\n{extra}"),
        Path::new("bench.toml"),
    )
    .unwrap();
    let fake = Arc::new(Mutex::new(fake));
    let mut opened = 0;
    let handle = fake.clone();
    let result = connect_with(
        &one_board_spec(),
        &bench,
        &repo().join("firmware/target/thumbv7m-none-eabi/release"),
        &lpc_dir(),
        ui,
        &mut |_selector, _chip| {
            opened += 1;
            Ok(Box::new(Shared(handle.clone())) as Box<dyn BoardProbe + Send>)
        },
    );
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
    // Identified, flashed, left running, and its log read.
    assert_eq!(
        fake.calls(),
        [
            Call::PartId,
            Call::Flash,
            Call::ResetAndRun,
            Call::RttAttach
        ]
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

#[test]
fn a_probe_attached_as_the_right_chip_but_wired_to_other_silicon_is_refused_before_writing() {
    // The probe attaches as an LPC1769 (both chips are a Cortex-M3 to it), but the boot ROM
    // answers an LPC1347's part ID: the power board is on the probe.
    let fake = FakeProbe::new(Chip::Lpc1769)
        .unwrap()
        .with_part_id(rig_probe::identity::part_id(Chip::Lpc1347));
    let (result, fake, opened) = connect_mf1_through("", fake);
    let e = result.err().unwrap().to_string();
    assert_eq!(opened, 1);
    assert!(
        e.contains("board mf1: flashing")
            && e.contains("reaches an LPC1347 (part ID 0x08020543), not an LPC1769"),
        "{e}"
    );
    let fake = fake.lock().unwrap();
    assert!(fake.flash_map().is_empty(), "{e}");
    assert!(!fake.calls().contains(&Call::Flash), "{:?}", fake.calls());
    assert_eq!(fake.core().iap_calls(), 1);
}

#[test]
fn a_flashed_boards_log_is_read_over_rtt_from_its_boot_line_through_the_run() {
    let boot = support::defmt_frames::mf_boot_then_alive(&lpc_dir().join("mf"));
    let fake = FakeProbe::new(Chip::Lpc1769).unwrap().with_rtt(boot, 7);
    let (result, fake, _) = connect_mf1_through("", fake);
    let mut host = result.unwrap();
    let board = &mut host.boards[0];
    assert_eq!(board.name, "mf1");
    // Connecting waited for the boot line: it is the last line read so far.
    let last = board.logs.last().expect("the boot line");
    assert_eq!(
        last.message,
        "boot board=MF address=1 version=0.1.0 chip=LPC1769"
    );
    assert_eq!(last.guest_us, Some(120));
    // The rest arrives while the run goes, and the end reads what is left.
    let log = board.log.as_mut().expect("an RTT log");
    let mut rest = Vec::new();
    for _ in 0..100 {
        rest.extend(log.poll());
        if !rest.is_empty() {
            break;
        }
        std::thread::sleep(std::time::Duration::from_millis(10));
    }
    rest.extend(log.finish());
    let messages: Vec<&str> = rest.iter().map(|l| l.message.as_str()).collect();
    assert_eq!(messages, ["alive uptime_ms=1000"]);
    let calls = fake.lock().unwrap().calls().to_vec();
    let flashed = calls.iter().position(|c| *c == Call::ResetAndRun).unwrap();
    let attached = calls.iter().position(|c| *c == Call::RttAttach).unwrap();
    assert!(flashed < attached, "{calls:?}");
}

#[test]
fn a_flashed_board_whose_log_stops_before_booting_is_refused_naming_what_it_logged() {
    // The probe goes away after a line that is not the boot line.
    let alive = support::defmt_frames::frame(
        &lpc_dir().join("mf"),
        "alive uptime_ms={=u32}",
        5,
        &[support::defmt_frames::Arg::U32(0)],
    );
    let fake = FakeProbe::new(Chip::Lpc1769)
        .unwrap()
        .with_rtt(alive, 64)
        .with_rtt_lost_at_end();
    let (result, _, _) = connect_mf1_through("", fake);
    let e = result.err().unwrap().to_string();
    assert!(
        e.starts_with("board mf1: flashed, but its defmt log over RTT could not be read: no debug probe is attached"),
        "{e}"
    );
}

/// Records what connecting shows.
#[derive(Default)]
struct Recorded {
    lines: Vec<String>,
    progress: Progress,
}

#[derive(Default)]
struct Progress {
    started: Vec<rig_probe::Phase>,
    bytes: u64,
}

impl FlashProgress for Progress {
    fn start(&mut self, phase: rig_probe::Phase, _total: Option<u64>) {
        self.started.push(phase);
    }
    fn advance(&mut self, _phase: rig_probe::Phase, bytes: u64) {
        self.bytes += bytes;
    }
    fn finish(&mut self, _phase: rig_probe::Phase) {}
}

impl rig_bench::connect::ConnectUi for Recorded {
    fn say(&mut self, line: String) {
        self.lines.push(line);
    }
    fn flash_progress(&mut self) -> &mut dyn FlashProgress {
        &mut self.progress
    }
}

#[test]
fn connecting_says_what_it_flashes_and_when_the_board_booted_with_flashing_progress() {
    let boot = support::defmt_frames::mf_boot_then_alive(&lpc_dir().join("mf"));
    let fake = FakeProbe::new(Chip::Lpc1769).unwrap().with_rtt(boot, 64);
    let mut ui = Recorded::default();
    let (result, _, _) = connect_mf1_showing("", fake, &mut ui);
    result.unwrap();
    assert_eq!(ui.lines.len(), 3, "{:?}", ui.lines);
    assert!(
        ui.lines[0].starts_with("mf1: flashing ") && ui.lines[0].ends_with("/mf"),
        "{:?}",
        ui.lines
    );
    assert!(
        ui.lines[1].starts_with("mf1: flashed ") && ui.lines[1].contains("of the LPC1769"),
        "{:?}",
        ui.lines
    );
    assert_eq!(
        ui.lines[2],
        "mf1: boot board=MF address=1 version=0.1.0 chip=LPC1769"
    );
    assert_eq!(
        ui.progress.started,
        [rig_probe::Phase::Erase, rig_probe::Phase::Program]
    );
    assert!(ui.progress.bytes > 0);
}

#[test]
fn every_image_is_checked_before_any_board_is_flashed() {
    // mf1's image is good, mf3's is the power board's: nothing is flashed, no probe opens.
    let spec = Scenario::parse(
        "name = \"t\"\nduration_ms = 10\n[bus]\nbaud = 1_000_000\n[[node]]\nkind = \"emulated-ia\"\nname = \"ia\"\npoll = [1, 3]\n[[node]]\nkind = \"qemu\"\nname = \"mf1\"\nfirmware = \"mf\"\naddress = 1\n[[node]]\nkind = \"qemu\"\nname = \"mf3\"\nfirmware = \"mf\"\naddress = 3\n",
        Path::new("t.toml"),
    )
    .unwrap();
    let (_far, port) = support::pty();
    let bench = BenchFile::parse(
        &format!(
            "[board.mf1]\nport = \"{port}\"\nflash = true\n[board.mf3]\nport = \"{port}\"\nflash = true\nelf = \"{}\"\n",
            lpc_dir().join("power").display()
        ),
        Path::new("bench.toml"),
    )
    .unwrap();
    let mut opened = 0;
    let result = connect_with(
        &spec,
        &bench,
        &repo().join("firmware/target/thumbv7m-none-eabi/release"),
        &lpc_dir(),
        &mut rig_bench::connect::Quiet::default(),
        &mut |_, _| {
            opened += 1;
            Err(ProbeError::NoProbe)
        },
    );
    let e = result.err().unwrap().to_string();
    assert!(e.starts_with("board mf3: flashing "), "{e}");
    assert_eq!(opened, 0, "no probe opened: {e}");
}
