//! Scenario specifications: `specs/*.toml`.
//!
//! A scenario names its topology (bus nodes: QEMU firmware images or emulated boards, each
//! with its bus address), its plant (which servos exist), its stimuli (orders the emulated IA
//! sends, at given times) and its expectations (servo positions and arrival times, bus health,
//! latency budgets). See `specs/README.md` for the format.
use std::path::{Path, PathBuf};

use serde::Deserialize;

/// A whole scenario file.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scenario {
    /// Short name, used in reports.
    pub name: String,
    /// What the scenario shows.
    #[serde(default)]
    pub description: String,
    /// How long to run after every board has booted, ms.
    pub duration_ms: u64,
    /// Bus line settings.
    #[serde(default)]
    pub bus: BusSpec,
    /// The bus nodes.
    #[serde(rename = "node")]
    pub nodes: Vec<NodeSpec>,
    /// The servos of the plant.
    #[serde(default, rename = "servo")]
    pub servos: Vec<ServoSpec>,
    /// Orders the emulated IA sends.
    #[serde(default, rename = "stimulus")]
    pub stimuli: Vec<Stimulus>,
    /// What must hold.
    #[serde(default, rename = "expect")]
    pub expectations: Vec<Expectation>,
}

/// Bus line settings.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BusSpec {
    /// Baud rate (8N1).
    #[serde(default = "default_baud")]
    pub baud: u32,
}

impl Default for BusSpec {
    fn default() -> Self {
        BusSpec {
            baud: default_baud(),
        }
    }
}

fn default_baud() -> u32 {
    1_000_000
}

/// One bus node.
#[derive(Debug, Clone, Deserialize)]
#[serde(tag = "kind", rename_all = "kebab-case", deny_unknown_fields)]
pub enum NodeSpec {
    /// A firmware image booted in QEMU.
    Qemu {
        /// Node name (trace and report labels).
        name: String,
        /// Board image: `ia`, `mf`, `power` (from the firmware build) or a path to an ELF.
        firmware: String,
        /// Bus address (MF: its address switches).
        address: u8,
        /// What its jumpers read (IA: strategy options; test MF images: an answer delay).
        #[serde(default)]
        jumpers: u8,
    },
    /// The emulated IA board: a scripted bus master.
    EmulatedIa {
        /// Node name.
        name: String,
        /// Addresses it polls in turn.
        poll: Vec<u8>,
        /// Time between two polls, ms.
        #[serde(default = "default_poll_period")]
        poll_period_ms: u64,
        /// How long it waits for an answer before counting a timeout, ms.
        #[serde(default = "default_answer_timeout")]
        answer_timeout_ms: u64,
        /// Discovery: before the scenario starts the IA polls every board of `poll` (waiting
        /// up to 50 ms for each answer) until each has answered once, or this long has passed.
        /// Boards still silent then are reported absent, and the scenario starts anyway.
        #[serde(default = "default_discovery")]
        discovery_ms: u64,
    },
}

fn default_discovery() -> u64 {
    1000
}

fn default_poll_period() -> u64 {
    10
}

fn default_answer_timeout() -> u64 {
    // The protocol's answer window (1 ms).
    u64::from(bus_protocol::timing::ANSWER_WINDOW_US) / 1000
}

impl NodeSpec {
    /// The node's name.
    pub fn name(&self) -> &str {
        match self {
            NodeSpec::Qemu { name, .. } | NodeSpec::EmulatedIa { name, .. } => name,
        }
    }
}

/// A servo of the plant, by global ID.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ServoSpec {
    /// Global servo ID (board × 10 + local).
    pub id: u8,
    /// PWM hobby servo or AX-12.
    #[serde(rename = "type")]
    pub kind: ServoKind,
    /// Start position, in the servo's destination units (PWM: 0.1 µs pulse; AX-12: 0-1023).
    pub initial: u16,
}

/// Servo technology.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ServoKind {
    /// Hobby servo on a PWM output.
    Pwm,
    /// Dynamixel AX-12 on the board's AX-12 bus.
    Ax12,
}

/// An order the emulated IA sends at a time.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Stimulus {
    /// When, ms after the scenario starts (the end of the IA's discovery).
    pub at_ms: u64,
    /// `Deplacement_Servo`: move time and `[global id, destination, max torque]` entries.
    pub move_servos: Option<MoveServosSpec>,
    /// Bytes the IA puts on the bus as they are (hex, spaces allowed: `"A5 51 00 13"`): to
    /// test how the boards and the trace cope with garbage.
    pub raw: Option<String>,
}

impl Stimulus {
    /// The `raw` bytes, if any; the error names the bad hex digit pair.
    pub fn raw_bytes(&self) -> Option<Result<Vec<u8>, String>> {
        let text = self.raw.as_ref()?;
        let digits: String = text.chars().filter(|c| !c.is_whitespace()).collect();
        if !digits.len().is_multiple_of(2) {
            return Some(Err(format!(
                "raw = \"{text}\": an odd number of hex digits (write each byte as two digits)"
            )));
        }
        Some(
            (0..digits.len())
                .step_by(2)
                .map(|i| {
                    u8::from_str_radix(&digits[i..i + 2], 16).map_err(|_| {
                        format!(
                            "raw = \"{text}\": `{}` is not a hex byte",
                            &digits[i..i + 2]
                        )
                    })
                })
                .collect(),
        )
    }
}

/// The payload of a `MoveServos` stimulus.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MoveServosSpec {
    /// Move time, ms.
    pub time_ms: u16,
    /// `[id, destination, torque]` per servo.
    pub servos: Vec<[u16; 3]>,
}

/// One expectation.
#[derive(Debug, Clone, Deserialize)]
#[serde(tag = "kind", rename_all = "kebab-case", deny_unknown_fields)]
pub enum Expectation {
    /// Servos reach their destinations `time_ms` ± `tolerance_pct` after the stimulus, within
    /// `spread_ms` of each other.
    Arrival {
        /// Index of the stimulus (0-based) whose moves are checked.
        stimulus: usize,
        /// Position tolerance, in the servo's units.
        #[serde(default = "default_position_tolerance")]
        position_tolerance: u16,
        /// Arrival time tolerance, percent of the move time.
        tolerance_pct: f64,
        /// Largest spread of arrival times, ms.
        spread_ms: f64,
    },
    /// Servos not named by any stimulus never move.
    OthersStill {
        /// Largest position change allowed, in the servo's units.
        #[serde(default = "default_position_tolerance")]
        position_tolerance: u16,
    },
    /// No corrupted frame, collision or answer timeout on the bus.
    NoBusErrors,
    /// A QEMU node's answer latency (question end to answer start, guest time) stays below.
    Latency {
        /// The node.
        node: String,
        /// Budget, µs.
        max_us: f64,
    },
}

fn default_position_tolerance() -> u16 {
    5
}

/// Why a spec file cannot be used. Messages name the file, the line and what was expected.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum SpecError {
    /// The file cannot be read.
    #[error("cannot read scenario {path}: {source}")]
    Unreadable {
        /// The file.
        path: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// TOML syntax or shape error.
    #[error("{path}:{line}:{column}: {message}")]
    Invalid {
        /// The file.
        path: PathBuf,
        /// 1-based line.
        line: usize,
        /// 1-based column.
        column: usize,
        /// What was wrong and what was expected.
        message: String,
    },
    /// Well-formed but inconsistent (e.g. a servo on a board that is not in the topology).
    #[error("{path}: {message}")]
    Inconsistent {
        /// The file.
        path: PathBuf,
        /// What is inconsistent.
        message: String,
    },
}

impl Scenario {
    /// Reads and checks a scenario file.
    pub fn load(path: &Path) -> Result<Scenario, SpecError> {
        let text = std::fs::read_to_string(path).map_err(|source| SpecError::Unreadable {
            path: path.to_path_buf(),
            source,
        })?;
        Scenario::parse(&text, path)
    }

    /// Parses scenario text; `path` names it in errors.
    pub fn parse(text: &str, path: &Path) -> Result<Scenario, SpecError> {
        let scenario: Scenario = toml::from_str(text).map_err(|e| {
            let (line, column) = e
                .span()
                .map(|span| line_col(text, span.start))
                .unwrap_or((1, 1));
            SpecError::Invalid {
                path: path.to_path_buf(),
                line,
                column,
                message: e.message().trim().to_string(),
            }
        })?;
        scenario
            .check()
            .map_err(|message| SpecError::Inconsistent {
                path: path.to_path_buf(),
                message,
            })?;
        Ok(scenario)
    }

    fn check(&self) -> Result<(), String> {
        for (i, pair) in self.stimuli.windows(2).enumerate() {
            if pair[1].at_ms < pair[0].at_ms {
                return Err(format!(
                    "stimulus {} (at_ms = {}) comes before stimulus {i} (at_ms = {}): list stimuli in time order",
                    i + 1,
                    pair[1].at_ms,
                    pair[0].at_ms
                ));
            }
        }
        for (i, stim) in self.stimuli.iter().enumerate() {
            match (&stim.move_servos, &stim.raw) {
                (Some(_), None) => {}
                (None, Some(_)) => {
                    if let Some(Err(e)) = stim.raw_bytes() {
                        return Err(format!("stimulus {i}: {e}"));
                    }
                }
                _ => {
                    return Err(format!(
                    "stimulus {i}: give exactly one of `move_servos = {{ ... }}` or `raw = \"..\"`"
                ))
                }
            }
        }
        let mut names = std::collections::HashSet::new();
        for node in &self.nodes {
            if !names.insert(node.name()) {
                return Err(format!("node name {:?} is used twice", node.name()));
            }
        }
        let boards: Vec<u8> = self
            .nodes
            .iter()
            .filter_map(|n| match n {
                NodeSpec::Qemu { address, .. } => Some(*address),
                NodeSpec::EmulatedIa { .. } => None,
            })
            .collect();
        for servo in &self.servos {
            let id = bus_protocol::address::GlobalServoId::new(servo.id)
                .map_err(|e| format!("servo {}: {e}", servo.id))?;
            if !boards.contains(&id.board().raw()) {
                return Err(format!(
                    "servo {} belongs to board {} which is not in the topology (nodes have addresses {boards:?})",
                    servo.id,
                    id.board().raw()
                ));
            }
            let is_ax12 = servo.id % 10 >= 6;
            if is_ax12 != (servo.kind == ServoKind::Ax12) {
                return Err(format!(
                    "servo {}: local id {} is {}, but the spec says {:?}",
                    servo.id,
                    servo.id % 10,
                    if is_ax12 {
                        "an AX-12 (6-9)"
                    } else {
                        "a PWM servo (0-5)"
                    },
                    servo.kind
                ));
            }
        }
        for (i, exp) in self.expectations.iter().enumerate() {
            match exp {
                Expectation::Arrival { stimulus, .. } if *stimulus >= self.stimuli.len() => {
                    return Err(format!(
                        "expectation {i}: stimulus {stimulus} does not exist ({} stimuli)",
                        self.stimuli.len()
                    ))
                }
                Expectation::Latency { node, .. } if !names.contains(node.as_str()) => {
                    return Err(format!("expectation {i}: no node named {node:?}"))
                }
                _ => {}
            }
        }
        Ok(())
    }
}

/// 1-based line and column of byte offset `at` in `text`.
fn line_col(text: &str, at: usize) -> (usize, usize) {
    let before = &text[..at.min(text.len())];
    let line = before.matches('\n').count() + 1;
    let column = before
        .rfind('\n')
        .map_or(before.len(), |nl| before.len() - nl - 1)
        + 1;
    (line, column)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn err(text: &str) -> String {
        Scenario::parse(text, Path::new("specs/bad.toml"))
            .unwrap_err()
            .to_string()
    }

    #[test]
    fn the_seed_scenario_parses() {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../specs/servo-move-seed.toml");
        let s = Scenario::load(&path).expect("parses");
        assert_eq!(s.nodes.len(), 3);
        assert_eq!(s.stimuli.len(), 1);
    }

    #[test]
    fn syntax_errors_name_file_line_and_expectation() {
        let e = err("name = \"x\"\nduration_ms = \"long\"\nnode = []\n");
        assert!(e.starts_with("specs/bad.toml:2:"), "{e}");
        assert!(e.contains("u64") || e.contains("integer"), "{e}");
    }

    #[test]
    fn unknown_fields_are_rejected_with_their_line() {
        let e = err("name = \"x\"\nduration_ms = 5\nnode = []\n\n[bus]\nbaudrate = 3\n");
        assert!(e.starts_with("specs/bad.toml:6:"), "{e}");
        assert!(e.contains("baudrate"), "{e}");
    }

    #[test]
    fn servo_on_a_missing_board_is_inconsistent() {
        let e = err(concat!(
            "name = \"x\"\nduration_ms = 5\n",
            "[[node]]\nkind = \"qemu\"\nname = \"mf1\"\nfirmware = \"mf\"\naddress = 1\n",
            "[[servo]]\nid = 27\ntype = \"ax12\"\ninitial = 0\n"
        ));
        assert!(e.contains("servo 27 belongs to board 2"), "{e}");
    }
}
