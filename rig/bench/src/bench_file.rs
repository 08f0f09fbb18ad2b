//! The bench file: which hardware plays which node of a spec, so one scenario file runs
//! unchanged in QEMU (`rig run SPEC`) or on the bench (`rig run SPEC --bench BENCH.toml`).
//!
//! ```toml
//! # An MF board behind a USB-RS485 adapter; the rig serves its AX-12s on a second adapter.
//! [board.mf1]
//! port = "/dev/serial/by-id/usb-FTDI_USB-RS485_Cable_FT1234-if00-port0"
//! echo = true               # the adapter hears its own transmission (default false)
//! rts_driver_enable = false # RTS drives the transceiver (kernel RS485 mode; default false)
//! ax12_port = "/dev/ttyUSB1"
//! ax12_echo = true
//! # Flash the spec's image (its real-chip build) through the debug probe before the run.
//! flash = true
//! probe = "1fc9:0143"      # which probe, when several are attached (VID:PID[:SERIAL])
//! # elf = "path/to/mf"     # another image (default: firmware/target/lpc/.../<firmware>)
//!
//! # Rehearsal without hardware: the spec's image in QEMU behind pseudo-terminals, opened as
//! # the adapters would be.
//! [board.mf3]
//! qemu = true
//! ```
//!
//! Boards on the same `port` share one adapter: the bus is one RS485 line, as on the robot.
//!
//! ```toml
//! # The adapters' round trip, which the robot's bus does not have: how long the emulated IA
//! # waits for an answer on the bench (default 5 ms; the spec's window if that is longer).
//! [bus]
//! answer_timeout_ms = 5
//! # An adapter hands over a frame in pieces: the rig puts a frame on its wire once it is
//! # complete (bus frames, AX-12 packets), and gives up on one that stays incomplete this
//! # long (default 20 ms: a board whose emulator was descheduled mid-frame resumes it).
//! reassembly_us = 20000
//! ```
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use rig_scenario::spec::{Expectation, NodeSpec, ServoKind};
use rig_scenario::Scenario;
use serde::Deserialize;

/// A parsed and checked bench file.
#[derive(Debug, Clone)]
pub struct BenchFile {
    /// Where it was read from.
    pub path: PathBuf,
    /// Its boards, by spec node name.
    pub boards: BTreeMap<String, BenchBoard>,
    /// The `[bus]` table.
    pub bus: BenchBus,
    text: String,
    spans: BTreeMap<String, usize>,
}

/// One board on the bench.
#[derive(Debug, Clone, PartialEq, Eq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BenchBoard {
    /// Its bus adapter.
    pub port: Option<PathBuf>,
    /// The bus adapter hears its own transmission (the rig drops the copy).
    #[serde(default)]
    pub echo: bool,
    /// RTS drives the RS485 transceiver's driver enable.
    #[serde(default)]
    pub rts_driver_enable: bool,
    /// The rig serves the spec's AX-12 models of this board on this port.
    pub ax12_port: Option<PathBuf>,
    /// The AX-12 adapter hears its own transmission.
    #[serde(default)]
    pub ax12_echo: bool,
    /// Rehearse: the spec's image in QEMU behind pseudo-terminals, free of the lockstep.
    #[serde(default)]
    pub qemu: bool,
    /// Flash the board through a debug probe before the run (the image is checked against
    /// the board's chip first).
    #[serde(default)]
    pub flash: bool,
    /// The probe (`VID:PID[:SERIAL]`), when several are attached.
    pub probe: Option<String>,
    /// The image to flash (default: the real-chip build of the spec's firmware).
    pub elf: Option<PathBuf>,
}

/// The bus on the bench.
#[derive(Debug, Clone, PartialEq, Eq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BenchBus {
    /// How long the emulated IA waits for an answer, ms (at least the spec's window): a USB
    /// adapter holds bytes back in both directions (its latency timer, 1 ms in low-latency
    /// mode), which the robot's bus does not.
    #[serde(default = "default_answer_timeout")]
    pub answer_timeout_ms: u64,
    /// Pieces of what a port hands over, read less than this apart, are one burst (µs); see
    /// [`crate::serial_node::SerialNode::with_reassembly`].
    #[serde(default = "default_reassembly")]
    pub reassembly_us: u64,
}

impl Default for BenchBus {
    fn default() -> Self {
        BenchBus {
            answer_timeout_ms: default_answer_timeout(),
            reassembly_us: default_reassembly(),
        }
    }
}

fn default_reassembly() -> u64 {
    20_000
}

fn default_answer_timeout() -> u64 {
    5
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct Raw {
    #[serde(default)]
    board: BTreeMap<String, toml::Spanned<BenchBoard>>,
    #[serde(default)]
    bus: BenchBus,
}

/// Why a bench file is refused: the rig's one file error (`file:line:column: ...`; syntax, an
/// unknown key or a wrong type is `Invalid`, a broken rule `Inconsistent`).
pub type BenchFileError = rig_scenario::FileError;

impl BenchFile {
    /// Reads and checks `path`.
    pub fn load(path: &Path) -> Result<BenchFile, BenchFileError> {
        let text = BenchFileError::read("bench file", path)?;
        BenchFile::parse(&text, path)
    }

    /// Parses bench-file text; `path` names it in errors.
    pub fn parse(text: &str, path: &Path) -> Result<BenchFile, BenchFileError> {
        let raw: Raw = BenchFileError::toml(text, path)?;
        if raw.bus.answer_timeout_ms == 0 {
            let at = text.find("answer_timeout_ms").unwrap_or(0);
            return Err(invalid(
                path,
                text,
                at,
                "`answer_timeout_ms` must be at least 1 ms".to_string(),
            ));
        }
        let mut file = BenchFile {
            path: path.to_path_buf(),
            boards: BTreeMap::new(),
            bus: raw.bus,
            text: text.to_string(),
            spans: BTreeMap::new(),
        };
        for (name, entry) in raw.board {
            let at = entry.span().start;
            let board = entry.into_inner();
            let problem = match (&board.port, board.qemu) {
                (Some(_), true) => Some("has both `port` and `qemu = true`: a board is either behind an adapter or rehearsed in QEMU"),
                (None, false) => Some("names no hardware: give its bus adapter (`port = \"/dev/ttyUSB0\"`) or rehearse it (`qemu = true`)"),
                (None, true) if board.ax12_port.is_some() => Some("is rehearsed in QEMU, whose AX-12 bus the rig serves itself: drop `ax12_port`"),
                (None, true) if board.flash || board.probe.is_some() || board.elf.is_some() => Some("is rehearsed in QEMU, which boots the spec's image itself: drop `flash`, `probe` and `elf`"),
                (Some(_), false) if !board.flash && (board.probe.is_some() || board.elf.is_some()) => Some("names a `probe` or an `elf` but does not flash: add `flash = true`"),
                _ => None,
            };
            if let Some(problem) = problem {
                return Err(invalid(path, text, at, format!("board {name} {problem}")));
            }
            file.spans.insert(name.clone(), at);
            file.boards.insert(name, board);
        }
        file.check_shared_ports()?;
        Ok(file)
    }

    /// Boards sharing an adapter must agree on how it works.
    fn check_shared_ports(&self) -> Result<(), BenchFileError> {
        let mut by_port: BTreeMap<&Path, (&str, &BenchBoard)> = BTreeMap::new();
        for (name, b) in &self.boards {
            let Some(port) = &b.port else { continue };
            match by_port.get(port.as_path()) {
                Some((first, a))
                    if (a.echo, a.rts_driver_enable) != (b.echo, b.rts_driver_enable) =>
                {
                    return Err(self.invalid_at(
                        name,
                        format!(
                            "board {name} shares {} with board {first} but sets `echo` or `rts_driver_enable` differently: one adapter works one way",
                            port.display()
                        ),
                    ));
                }
                Some(_) => {}
                None => {
                    by_port.insert(port, (name, b));
                }
            }
        }
        Ok(())
    }

    /// Checks the file against `scenario`: every board plays a board node of the spec, and
    /// every board node of the spec is on the bench.
    pub fn check_against(&self, scenario: &Scenario) -> Result<(), BenchFileError> {
        let boards: Vec<&str> = scenario
            .nodes
            .iter()
            .filter_map(|n| match n {
                NodeSpec::Qemu { name, .. } => Some(name.as_str()),
                _ => None,
            })
            .collect();
        for name in self.boards.keys() {
            if !boards.contains(&name.as_str()) {
                return Err(self.invalid_at(
                    name,
                    format!(
                        "board {name} is not a board of scenario {} (its boards: {})",
                        scenario.name,
                        boards.join(", ")
                    ),
                ));
            }
        }
        if let Some(missing) = boards.iter().find(|b| !self.boards.contains_key(**b)) {
            return Err(invalid(
                &self.path,
                &self.text,
                0,
                format!(
                    "scenario {} has board {missing}, which the bench file does not place: add `[board.{missing}]` with its `port` (or `qemu = true`)",
                    scenario.name
                ),
            ));
        }
        Ok(())
    }

    /// `scenario` as it runs on this bench: the emulated IA waits [`BenchBus::answer_timeout_ms`]
    /// for an answer if the spec's window is shorter, and answer-latency budgets are not
    /// judged (the rig measures behind the adapters: the figures stay in the report); a
    /// warning says each.
    pub fn adapt(&self, scenario: &Scenario) -> Scenario {
        let mut s = scenario.clone();
        let path = self.path.display().to_string();
        let warnings = &mut s.warnings;
        s.expectations.retain(|e| match e {
            Expectation::Latency { node, max_us } => {
                warnings.push(format!(
                    "{path}: {node}'s answer latency < {max_us} µs is not judged on the bench: the rig measures it behind the adapter, on the host clock (the figures are in the report)"
                ));
                false
            }
            _ => true,
        });
        // A real board's servos are its own: the rig sees its AX-12s only when it serves them
        // (`ax12_port`), its PWM outputs never. A rehearsed board's PWM outputs it sees, but
        // their timing is the emulated board's clock, which does not keep the host's.
        let moved = scenario.moved_servos();
        for node in &scenario.nodes {
            let NodeSpec::Qemu { name, address, .. } = node else {
                continue;
            };
            let Some(b) = self.boards.get(name) else {
                continue;
            };
            for servo in scenario.servos.iter().filter(|v| v.board() == *address) {
                let why = match (servo.kind, b.qemu) {
                    (ServoKind::Pwm, true) if moved.contains(&servo.id) => {
                        s.untimed_servos.push(servo.id);
                        s.warnings.push(format!(
                            "{path}: servo {}'s arrival time on {name} is not judged in a rehearsal: a rehearsed board times its PWM ramps by QEMU's instruction clock, which runs slow against the host's (the report's Clock section says how much)",
                            servo.id
                        ));
                        continue;
                    }
                    (ServoKind::Pwm, false) => "the rig cannot see a real board's PWM outputs",
                    (ServoKind::Ax12, false) if b.ax12_port.is_none() => {
                        "the board's AX-12 bus has no `ax12_port`, so the rig does not serve it"
                    }
                    _ => continue,
                };
                s.unobserved_servos.push(servo.id);
                s.warnings.push(format!(
                    "{path}: servo {} on {name} is not judged on the bench (arrival, stillness): {why}",
                    servo.id
                ));
            }
        }
        let bench_ms = self.bus.answer_timeout_ms;
        for node in &mut s.nodes {
            if let NodeSpec::EmulatedIa {
                name,
                answer_timeout_ms,
                ..
            } = node
            {
                if *answer_timeout_ms < bench_ms {
                    s.warnings.push(format!(
                        "{}: on the bench {name} waits up to {bench_ms} ms for an answer (the spec says {answer_timeout_ms} ms): the adapters' round trip, `[bus] answer_timeout_ms`",
                        self.path.display()
                    ));
                    *answer_timeout_ms = bench_ms;
                }
            }
        }
        s
    }

    fn invalid_at(&self, board: &str, message: String) -> BenchFileError {
        let at = self.spans.get(board).copied().unwrap_or(0);
        invalid(&self.path, &self.text, at, message)
    }
}

fn invalid(path: &Path, text: &str, at: usize, message: String) -> BenchFileError {
    BenchFileError::inconsistent(path, text, at, message)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn err(text: &str) -> String {
        BenchFile::parse(text, Path::new("bench.toml"))
            .unwrap_err()
            .to_string()
    }

    #[test]
    fn a_board_behind_an_adapter_and_a_rehearsed_one() {
        let f = BenchFile::parse(
            "[board.mf1]\nport = \"/dev/ttyUSB0\"\necho = true\nax12_port = \"/dev/ttyUSB1\"\n\n[board.mf3]\nqemu = true\n",
            Path::new("bench.toml"),
        )
        .unwrap();
        assert_eq!(f.boards.len(), 2);
        let mf1 = &f.boards["mf1"];
        assert_eq!(mf1.port.as_deref(), Some(Path::new("/dev/ttyUSB0")));
        assert!(mf1.echo && !mf1.rts_driver_enable && !mf1.qemu);
        assert_eq!(mf1.ax12_port.as_deref(), Some(Path::new("/dev/ttyUSB1")));
        assert!(f.boards["mf3"].qemu);
    }

    #[test]
    fn bad_entries_are_refused_with_their_place_and_the_fix() {
        assert_eq!(
            err("[board.mf1]\nbaud = 9600\n"),
            "bench.toml:2:1: unknown field `baud`, expected one of `port`, `echo`, `rts_driver_enable`, `ax12_port`, `ax12_echo`, `qemu`, `flash`, `probe`, `elf`"
        );
        let e = err("\n[board.mf1]\necho = true\n");
        assert!(
            e.starts_with("bench.toml:2:1: board mf1 names no hardware"),
            "{e}"
        );
        assert!(e.contains("port = "), "{e}");
        let e = err("[board.mf1]\nport = \"/dev/ttyUSB0\"\nqemu = true\n");
        assert!(e.contains("both `port` and `qemu = true`"), "{e}");
        let e = err("[board.mf1]\nqemu = true\nax12_port = \"/dev/ttyUSB1\"\n");
        assert!(e.contains("drop `ax12_port`"), "{e}");
        let e = err("[board.mf1]\nqemu = true\nflash = true\n");
        assert!(e.contains("drop `flash`, `probe` and `elf`"), "{e}");
        let e = err("[board.mf1]\nport = \"/dev/ttyUSB0\"\nprobe = \"1fc9:0143\"\n");
        assert!(e.contains("add `flash = true`"), "{e}");
    }

    #[test]
    fn the_bench_widens_the_answer_window_and_says_so() {
        let spec = Scenario::parse(
            "name = \"t\"\nduration_ms = 10\n[bus]\nbaud = 1_000_000\n[[node]]\nkind = \"emulated-ia\"\nname = \"ia\"\npoll = [1]\n[[node]]\nkind = \"qemu\"\nname = \"mf1\"\nfirmware = \"mf\"\naddress = 1\n",
            Path::new("t.toml"),
        )
        .unwrap();
        let window = |s: &Scenario| {
            s.nodes
                .iter()
                .find_map(|n| match n {
                    NodeSpec::EmulatedIa {
                        answer_timeout_ms, ..
                    } => Some(*answer_timeout_ms),
                    _ => None,
                })
                .unwrap()
        };
        let f = BenchFile::parse("[board.mf1]\nqemu = true\n", Path::new("b.toml")).unwrap();
        let adapted = f.adapt(&spec);
        assert_eq!((window(&spec), window(&adapted)), (1, 5));
        assert_eq!(adapted.warnings.len(), 1);
        assert!(
            adapted.warnings[0].contains("waits up to 5 ms"),
            "{:?}",
            adapted.warnings
        );
        let f = BenchFile::parse(
            "[bus]\nanswer_timeout_ms = 1\n[board.mf1]\nqemu = true\n",
            Path::new("b.toml"),
        )
        .unwrap();
        let same = f.adapt(&spec);
        assert_eq!(window(&same), 1);
        assert!(same.warnings.is_empty());
        assert!(err("[bus]\nanswer_timeout_ms = 0\n")
            .starts_with("bench.toml:2:1: `answer_timeout_ms` must be at least 1 ms"));
    }

    #[test]
    fn latency_budgets_are_not_judged_behind_an_adapter_and_a_warning_says_so() {
        let spec = Scenario::parse(
            "name = \"t\"\nduration_ms = 10\n[bus]\nbaud = 1_000_000\n[[node]]\nkind = \"emulated-ia\"\nname = \"ia\"\npoll = [1]\nanswer_timeout_ms = 5\n[[node]]\nkind = \"qemu\"\nname = \"mf1\"\nfirmware = \"mf\"\naddress = 1\n[[expect]]\nkind = \"latency\"\nnode = \"mf1\"\nmax_us = 500.0\n[[expect]]\nkind = \"no-bus-errors\"\n",
            Path::new("t.toml"),
        )
        .unwrap();
        let f = BenchFile::parse("[board.mf1]\nqemu = true\n", Path::new("b.toml")).unwrap();
        let adapted = f.adapt(&spec);
        assert_eq!(spec.expectations.len(), 2);
        assert_eq!(adapted.expectations.len(), 1);
        assert!(!matches!(
            adapted.expectations[0],
            Expectation::Latency { .. }
        ));
        assert_eq!(adapted.warnings.len(), 1, "{:?}", adapted.warnings);
        assert!(adapted.warnings[0]
            .contains("mf1's answer latency < 500 µs is not judged on the bench"));
    }

    #[test]
    fn servos_the_rig_cannot_see_on_the_bench_are_not_judged_and_a_warning_says_which() {
        let spec = Scenario::parse(
            &std::fs::read_to_string(
                Path::new(env!("CARGO_MANIFEST_DIR")).join("../../specs/servo-move-seed.toml"),
            )
            .unwrap(),
            Path::new("servo-move-seed.toml"),
        )
        .unwrap();
        let adapt = |text: &str| {
            BenchFile::parse(text, Path::new("b.toml"))
                .unwrap()
                .adapt(&spec)
        };
        // Rehearsed in QEMU: the rig serves its AX-12s and reads its PWM over the I/O link,
        // but the PWM ramps follow the emulated board's slow clock.
        let rehearsed = adapt("[board.mf1]\nqemu = true\n[board.mf3]\nqemu = true\n");
        assert!(rehearsed.unobserved_servos.is_empty());
        assert_eq!(rehearsed.untimed_servos, [12], "servo 10 is not moved");
        assert!(rehearsed.warnings.iter().any(|w| w
            .contains("servo 12's arrival time on mf1 is not judged in a rehearsal")
            && w.contains("QEMU's instruction clock")));
        // mf1 (servos 10, 12 PWM; 17 AX-12) behind an adapter, its AX-12 bus served; mf3
        // (36, 38 AX-12) behind one without: its AX-12s are its own.
        let bench = adapt(
            "[board.mf1]\nport = \"/dev/ttyUSB0\"\nax12_port = \"/dev/ttyUSB1\"\n[board.mf3]\nport = \"/dev/ttyUSB2\"\n",
        );
        assert_eq!(bench.unobserved_servos, [10, 12, 36, 38]);
        let servo_warnings: Vec<&String> = bench
            .warnings
            .iter()
            .filter(|w| w.contains("is not judged on the bench (arrival, stillness)"))
            .collect();
        assert_eq!(servo_warnings.len(), 4, "{:?}", bench.warnings);
        assert!(
            servo_warnings[1].contains("servo 12 on mf1")
                && servo_warnings[1].contains("PWM outputs")
        );
        assert!(
            servo_warnings[2].contains("servo 36 on mf3")
                && servo_warnings[2].contains("no `ax12_port`")
        );
    }

    #[test]
    fn boards_on_one_adapter_must_agree_on_it() {
        let e = err("[board.mf1]\nport = \"/dev/ttyUSB0\"\necho = true\n[board.mf3]\nport = \"/dev/ttyUSB0\"\n");
        assert!(
            e.starts_with("bench.toml:4:1: board mf3 shares /dev/ttyUSB0 with board mf1"),
            "{e}"
        );
        BenchFile::parse(
            "[board.mf1]\nport = \"/dev/ttyUSB0\"\n[board.mf3]\nport = \"/dev/ttyUSB0\"\n",
            Path::new("bench.toml"),
        )
        .expect("two boards on one adapter");
    }

    #[test]
    fn the_file_must_place_exactly_the_specs_boards() {
        let spec = Scenario::parse(
            "name = \"t\"\nduration_ms = 10\n[bus]\nbaud = 1_000_000\n[[node]]\nkind = \"emulated-ia\"\nname = \"ia\"\npoll = [1]\n[[node]]\nkind = \"qemu\"\nname = \"mf1\"\nfirmware = \"mf\"\naddress = 1\n",
            Path::new("t.toml"),
        )
        .unwrap();
        let file = |text: &str| BenchFile::parse(text, Path::new("bench.toml")).unwrap();
        file("[board.mf1]\nqemu = true\n")
            .check_against(&spec)
            .unwrap();
        let e = file("[board.mf1]\nqemu = true\n[board.mf2]\nqemu = true\n")
            .check_against(&spec)
            .unwrap_err()
            .to_string();
        assert_eq!(
            e,
            "bench.toml:3:1: board mf2 is not a board of scenario t (its boards: mf1)"
        );
        let e = file("").check_against(&spec).unwrap_err().to_string();
        assert!(
            e.contains("has board mf1, which the bench file does not place: add `[board.mf1]`"),
            "{e}"
        );
        let e = file("[board.ia]\nqemu = true\n[board.mf1]\nqemu = true\n")
            .check_against(&spec)
            .unwrap_err()
            .to_string();
        assert!(e.contains("board ia is not a board of scenario t"), "{e}");
    }
}
