//! Connecting a spec's boards as a bench file places them: a [`HostBoards`] for
//! `rig_scenario::run::run_on_host`.
//!
//! - a board behind an adapter: its port opened as [`crate::serial::open`] opens adapters,
//!   one [`SerialNode`] per port (boards on one adapter share it, named `mf1+mf3`), and its
//!   AX-12 adapter, if any, served with the spec's models;
//! - a rehearsed board (`qemu = true`): the spec's image in QEMU on host time, its bus and
//!   AX-12 UARTs on pseudo-terminals, opened exactly as the adapters are. Its I/O link stays
//!   QEMU's socket (a real board has pins): the straps come from the spec's node.
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::{Duration, Instant};

use bus_hub::BusNode;
use rig_qemu::{BoardConfig, Firmware, QemuBoard, Straps, Timing, Uart};
use rig_scenario::run::host::{HostBoard, HostBoards};
use rig_scenario::run::resolve_firmware;
use rig_scenario::spec::NodeSpec;
use rig_scenario::Scenario;

use crate::bench_file::{BenchBoard, BenchFile, BenchFileError};
use crate::rtt_log::RttBoardLog;
use crate::serial::{open, SerialSettings};
use crate::serial_node::{DynamixelFrames, SerialNode};
use crate::BenchError;
use rig_probe::defmt_log::RttLog;

/// How long a rehearsed board may take to log its boot line (wall time).
const BOOT_TIMEOUT: Duration = Duration::from_secs(10);

/// Baud rate of the AX-12 bus (the AX-12's factory setting, as in QEMU runs).
pub const AX12_BAUD: u32 = 1_000_000;

/// Opens a debug probe on a chip (the real one: [`rig_probe::ProbeRsProbe::open`]; tests
/// pass a fake).
pub type OpenProbe<'a> = dyn FnMut(
        Option<&rig_probe::Selector>,
        rig_probe::Chip,
    ) -> Result<Box<dyn rig_probe::BoardProbe + Send>, rig_probe::ProbeError>
    + 'a;

/// What connecting shows the user: a line per step that takes a while (flashing a board,
/// waiting for it to boot) and flashing progress. The CLI prints the lines and draws progress
/// bars; [`Quiet`] shows nothing.
pub trait ConnectUi {
    /// A line to show.
    fn say(&mut self, line: String);
    /// Where flashing a board reports its progress.
    fn flash_progress(&mut self) -> &mut dyn rig_probe::FlashProgress;
}

/// Shows nothing.
#[derive(Default)]
pub struct Quiet(rig_probe::NoProgress);

impl ConnectUi for Quiet {
    fn say(&mut self, _line: String) {}
    fn flash_progress(&mut self) -> &mut dyn rig_probe::FlashProgress {
        &mut self.0
    }
}

/// Why flashing a board before the run failed.
#[derive(Debug, thiserror::Error)]
pub enum FlashError {
    /// The spec's firmware does not name a board the rig knows how to flash.
    #[error("its firmware `{firmware}` is not a board image the rig can flash (ia, mf, power): give `elf`")]
    UnknownBoard {
        /// The spec's firmware.
        firmware: String,
    },
    /// The image cannot be read as an ELF.
    #[error(transparent)]
    Elf(#[from] rig_probe::ElfError),
    /// The image is not for this chip and board (checked before anything opens).
    #[error(transparent)]
    Image(#[from] rig_probe::ImageError),
    /// The chip's description did not load.
    #[error(transparent)]
    Target(#[from] rig_probe::TargetError),
    /// The `probe` selector is malformed.
    #[error(transparent)]
    Selector(#[from] rig_probe::BadSelector),
    /// The probe failed (none attached, several, the wrong core, a write that failed).
    #[error(transparent)]
    Probe(#[from] rig_probe::ProbeError),
    /// The image's log cannot be read over RTT (no control block, no defmt table).
    #[error(transparent)]
    Log(#[from] rig_probe::defmt_log::LogError),
}

/// Why the bench could not be connected.
#[derive(Debug, thiserror::Error)]
pub enum ConnectError {
    /// Flashing a board through its probe failed.
    #[error("board {board}: flashing {elf}: {source}")]
    Flash {
        /// The board.
        board: String,
        /// The image.
        elf: PathBuf,
        /// Why (boxed: probe-rs's errors are large).
        source: Box<FlashError>,
    },
    /// The bench file does not fit the spec.
    #[error(transparent)]
    File(#[from] BenchFileError),
    /// A port could not be opened.
    #[error("board {board}: {source}")]
    Port {
        /// The board.
        board: String,
        /// Why.
        source: BenchError,
    },
    /// A rehearsed board's image is missing or unusable.
    #[error("board {board}: {source}")]
    Firmware {
        /// The board.
        board: String,
        /// Why.
        source: rig_qemu::FirmwareError,
    },
    /// A rehearsed board's QEMU did not start.
    #[error("board {board}: {source}")]
    Qemu {
        /// The board.
        board: String,
        /// Why.
        source: rig_qemu::QemuError,
    },
    /// A flashed board's log over RTT did not show it booting.
    #[error("board {board}: flashed, but {source}")]
    Log {
        /// The board.
        board: String,
        /// Why.
        source: crate::rtt_log::BootError,
    },
    /// The thread that reads a flashed board's RTT log did not start.
    #[error("board {board}: cannot start reading its RTT log: {source}")]
    LogThread {
        /// The board.
        board: String,
        /// Why.
        source: std::io::Error,
    },
    /// A rehearsed board did not log its boot line.
    #[error(
        "board {board}: QEMU did not log the firmware's boot line within {secs} s (its log: {log})"
    )]
    NoBoot {
        /// The board.
        board: String,
        /// Time allowed.
        secs: u64,
        /// What it logged.
        log: String,
    },
    /// A port opened but its node could not be set up.
    #[error("board {board}: {source}")]
    Node {
        /// The board.
        board: String,
        /// Why.
        source: bus_hub::NodeError,
    },
}

/// Opens everything `bench` places for `scenario`, flashing the boards that say `flash`
/// through the real probes first; the boards are in spec order. `firmware_dir` holds the QEMU
/// images (rehearsals), `lpc_firmware_dir` the real-chip ones (flashing).
pub fn connect(
    scenario: &Scenario,
    bench: &BenchFile,
    firmware_dir: &Path,
    lpc_firmware_dir: &Path,
    ui: &mut dyn ConnectUi,
) -> Result<HostBoards, ConnectError> {
    connect_with(
        scenario,
        bench,
        firmware_dir,
        lpc_firmware_dir,
        ui,
        &mut |selector, chip| {
            rig_probe::ProbeRsProbe::open(selector, chip)
                .map(|p| Box::new(p) as Box<dyn rig_probe::BoardProbe + Send>)
        },
    )
}

/// [`connect`], opening probes with `open_probe`.
pub fn connect_with(
    scenario: &Scenario,
    bench: &BenchFile,
    firmware_dir: &Path,
    lpc_firmware_dir: &Path,
    ui: &mut dyn ConnectUi,
    open_probe: &mut OpenProbe<'_>,
) -> Result<HostBoards, ConnectError> {
    bench.check_against(scenario)?;
    // Every image is checked before any probe opens, and flashed before any port opens; a
    // flashed board's log is read over RTT from then on, and it must show the board booting.
    let mut checked = Vec::new();
    for node in &scenario.nodes {
        let NodeSpec::Qemu { name, firmware, .. } = node else {
            continue;
        };
        let b = &bench.boards[name];
        if b.flash {
            let path = b
                .elf
                .clone()
                .unwrap_or_else(|| resolve_firmware(lpc_firmware_dir, firmware));
            let image = check_image(firmware, b, &path).map_err(|source| ConnectError::Flash {
                board: name.clone(),
                elf: path.clone(),
                source: Box::new(source),
            })?;
            checked.push((name, path, image));
        }
    }
    let mut rtt: BTreeMap<String, (RttBoardLog, Vec<rig_qemu::LogLine>)> = BTreeMap::new();
    for (name, path, image) in checked {
        ui.say(format!("{name}: flashing {}", path.display()));
        let (probe, report) = flash(&image, open_probe, ui.flash_progress()).map_err(|source| {
            ConnectError::Flash {
                board: name.clone(),
                elf: path,
                source: Box::new(source),
            }
        })?;
        ui.say(format!(
            "{name}: flashed {} bytes of the {} ({} sectors erased, {} pages written); waiting for its boot line over RTT",
            report.bytes, report.chip, report.sectors_erased, report.pages_programmed
        ));
        let mut log = RttBoardLog::start(name, probe, image.log).map_err(|source| {
            ConnectError::LogThread {
                board: name.clone(),
                source,
            }
        })?;
        let lines = log
            .wait_for_boot(BOOT_TIMEOUT)
            .map_err(|source| ConnectError::Log {
                board: name.clone(),
                source,
            })?;
        if let Some(boot) = lines.last() {
            ui.say(format!("{name}: {}", boot.message));
        }
        rtt.insert(name.clone(), (log, lines));
    }
    let reassembly_ns = bench.bus.reassembly_us * 1000;
    let mut host = HostBoards::default();
    // Adapters by port, with the boards on each, in spec order.
    let mut ports: BTreeMap<PathBuf, (Vec<String>, BenchBoard)> = BTreeMap::new();
    let mut port_order: Vec<PathBuf> = Vec::new();
    for node in &scenario.nodes {
        let NodeSpec::Qemu {
            name,
            firmware,
            address,
            jumpers,
        } = node
        else {
            continue;
        };
        let b = &bench.boards[name];
        if b.qemu {
            let (board, bus, ax12) = rehearse(
                name,
                &resolve_firmware(firmware_dir, firmware),
                Straps {
                    address_switches: *address,
                    jumpers: *jumpers,
                },
                reassembly_ns,
                scenario.bus.baud,
            )?;
            host.bus.push(bus);
            host.ax12.push((name.clone(), ax12));
            host.boards.push(board);
            continue;
        }
        let port = b
            .port
            .clone()
            .expect("the bench file checked: port or qemu");
        let entry = ports.entry(port.clone()).or_insert_with(|| {
            port_order.push(port.clone());
            (Vec::new(), b.clone())
        });
        entry.0.push(name.clone());
        if let Some(ax12) = &b.ax12_port {
            let p = PortUse {
                baud: AX12_BAUD,
                rts_driver_enable: false,
                echo: b.ax12_echo,
                reassembly_ns,
                bus: false,
            };
            let node = serial_node(name, name, ax12, p)?;
            host.ax12.push((name.clone(), node));
        }
        let mut board = HostBoard::hardware(name.clone(), *address);
        if let Some((log, lines)) = rtt.remove(name) {
            board.log = Some(Box::new(log));
            board.logs = lines;
        }
        host.boards.push(board);
    }
    for port in port_order {
        let (names, b) = &ports[&port];
        let p = PortUse {
            baud: scenario.bus.baud,
            rts_driver_enable: b.rts_driver_enable,
            echo: b.echo,
            reassembly_ns,
            bus: true,
        };
        let node = serial_node(&names[0], &names.join("+"), &port, p)?;
        host.bus.push(node);
    }
    Ok(host)
}

/// How a port is opened and read.
#[derive(Clone, Copy)]
struct PortUse {
    baud: u32,
    rts_driver_enable: bool,
    echo: bool,
    reassembly_ns: u64,
    /// The robot's bus (bus frames), not an AX-12 bus (Dynamixel packets).
    bus: bool,
}

/// An image checked for the board the spec's `firmware` names and its chip, the log it
/// writes over RTT, and the probe that is to flash it.
struct Checked {
    image: rig_probe::FlashImage,
    log: RttLog,
    selector: Option<rig_probe::Selector>,
}

/// Checks `elf` for the board the spec's `firmware` names and its chip, and the bench
/// entry's `probe`, before any probe is opened.
fn check_image(firmware: &str, b: &BenchBoard, elf: &Path) -> Result<Checked, FlashError> {
    let stem = Path::new(firmware)
        .file_stem()
        .map_or(firmware.to_string(), |s| s.to_string_lossy().into_owned());
    let board: rig_probe::Board = stem.parse().map_err(|_| FlashError::UnknownBoard {
        firmware: firmware.to_string(),
    })?;
    let chip = board.chip();
    let elf = rig_probe::Elf::read(elf)?;
    let image =
        rig_probe::FlashImage::check(&elf, chip, Some(board), &rig_probe::MemoryLayout::of(chip)?)?;
    let selector = b
        .probe
        .as_deref()
        .map(str::parse::<rig_probe::Selector>)
        .transpose()?;
    let log = RttLog::new(&elf, Instant::now())?;
    Ok(Checked {
        image,
        log,
        selector,
    })
}

/// Flashes a checked image through its probe and lets the board run; returns the probe,
/// still attached, and what flashing did.
fn flash(
    c: &Checked,
    open_probe: &mut OpenProbe<'_>,
    progress: &mut dyn rig_probe::FlashProgress,
) -> Result<
    (
        Box<dyn rig_probe::BoardProbe + Send>,
        rig_probe::FlashReport,
    ),
    FlashError,
> {
    let mut probe = open_probe(c.selector.as_ref(), c.image.chip())?;
    let report = rig_probe::flash_and_run(probe.as_mut(), &c.image, progress)?;
    Ok((probe, report))
}

fn serial_node(
    board: &str,
    node: &str,
    path: &Path,
    p: PortUse,
) -> Result<Box<dyn BusNode>, ConnectError> {
    let PortUse {
        baud,
        rts_driver_enable,
        echo,
        reassembly_ns,
        bus,
    } = p;
    let opened = open(&SerialSettings {
        rts_driver_enable,
        ..SerialSettings::new(path, baud)
    })
    .map_err(|source| ConnectError::Port {
        board: board.to_string(),
        source,
    })?;
    let node = SerialNode::new(node, opened.port, echo).map_err(|source| ConnectError::Node {
        board: board.to_string(),
        source,
    })?;
    let node = node.with_reassembly(reassembly_ns);
    Ok(Box::new(if bus {
        node.with_bus_frames()
    } else {
        node.with_frames(DynamixelFrames::default())
    }))
}

/// A rehearsed board, its bus node and its AX-12 bus node.
type Rehearsed = (HostBoard, Box<dyn BusNode>, Box<dyn BusNode>);

/// Boots `elf` in QEMU with guest time following host time ([`Timing::Realtime`]: QEMU's
/// instruction clock, aligned to the host's, and `wfi` in idle, which QEMU sleeps through),
/// with its bus and AX-12 UARTs on pseudo-terminals, and opens them as adapters.
fn rehearse(
    name: &str,
    elf: &Path,
    straps: Straps,
    reassembly_ns: u64,
    baud: u32,
) -> Result<Rehearsed, ConnectError> {
    let firmware = Firmware::load(elf).map_err(|source| ConnectError::Firmware {
        board: name.to_string(),
        source,
    })?;
    let config = BoardConfig {
        straps,
        timing: Timing::Realtime,
        pty: [true, true, false],
        ..BoardConfig::new(name)
    };
    let qemu =
        QemuBoard::spawn(Arc::new(firmware), &config).map_err(|source| ConnectError::Qemu {
            board: name.to_string(),
            source,
        })?;
    // A bench board is up before the run starts (someone powered it): wait for its boot line.
    let mut logs = Vec::new();
    let deadline = Instant::now() + BOOT_TIMEOUT;
    loop {
        let left = deadline.saturating_duration_since(Instant::now());
        match qemu.logs().recv_timeout(left) {
            Ok(line) => {
                let booted = line.message.starts_with("boot ");
                logs.push(line);
                if booted {
                    break;
                }
            }
            Err(_) => {
                return Err(ConnectError::NoBoot {
                    board: name.to_string(),
                    secs: BOOT_TIMEOUT.as_secs(),
                    log: crate::rtt_log::joined(&logs),
                })
            }
        }
    }
    // Opened once the firmware has configured its UARTs: QEMU then set the terminal's
    // modes its own way (output post-processing on), which the opening sets back to raw.
    let pty = |uart| qemu.pty(uart).expect("configured as a pty").to_path_buf();
    let p = PortUse {
        baud,
        rts_driver_enable: false,
        echo: false,
        reassembly_ns,
        bus: true,
    };
    let bus = serial_node(name, name, &pty(Uart::Bus), p)?;
    let ax12 = serial_node(
        name,
        name,
        &pty(Uart::Aux),
        PortUse {
            baud: AX12_BAUD,
            bus: false,
            ..p
        },
    )?;
    let board = HostBoard {
        qemu: Some(qemu),
        logs,
        ..HostBoard::hardware(name, straps.address_switches)
    };
    Ok((board, bus, ax12))
}
