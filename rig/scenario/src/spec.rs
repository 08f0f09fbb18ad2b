//! Scenario specifications: `specs/*.toml`.
//!
//! A scenario names its topology (bus nodes: QEMU firmware images or emulated boards, each
//! with its bus address), its plant (which servos exist), its stimuli (orders the emulated IA
//! sends, at given times) and its expectations (servo positions and arrival times, bus health,
//! latency budgets). See `specs/README.md` for the format.
use std::path::Path;

use serde::Deserialize;

use crate::match_spec::MatchSpec;
use crate::motion_spec::{
    order_problem, ChassisSpec, GotoSpec, MotionOrder, RotateSpec, SpeedLimitsSpec, StopSpec,
    StraightSpec,
};
use crate::power_spec::PowerSpec;

/// A whole scenario file.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scenario {
    /// Short name, used in reports.
    pub name: String,
    /// What the scenario shows.
    #[serde(default)]
    pub description: String,
    /// How long to run, ms: after the emulated IA's discovery (its time zero), or, without
    /// an emulated IA, from the boot.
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
    /// The robot's chassis, driven by one MF board (motion scenarios).
    pub chassis: Option<ChassisSpec>,
    /// The battery and emergency stop around the power board.
    pub power: Option<PowerSpec>,
    /// The match: the IA board's panel (jack, colour, strategy) and the opponents.
    #[serde(rename = "match")]
    pub r#match: Option<MatchSpec>,
    /// What cannot hold as written, though the spec is valid (`file:line:column: ...`): found
    /// when the file is read, printed before anything boots and kept in `report.json`.
    #[serde(skip)]
    pub warnings: Vec<String>,
    /// The file's text, as read: every run directory keeps it (`scenario.toml`), so a run
    /// can be replayed without its spec at hand.
    #[serde(skip)]
    pub source: String,
    /// Servos whose position the rig cannot see where this run goes (on the bench, a real
    /// board's PWM outputs, and its AX-12s when the rig does not serve them): their arrival
    /// and stillness are not judged, and a warning says so.
    #[serde(skip)]
    pub unobserved_servos: Vec<u8>,
    /// Servos the rig sees but whose arrival time it does not judge where this run goes (a
    /// rehearsed board's PWM outputs: their ramps follow the emulated board's clock, which
    /// does not keep the host's); a warning says so.
    #[serde(skip)]
    pub untimed_servos: Vec<u8>,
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
    /// A firmware image booted in QEMU. One at address 0 (`firmware = "ia"`) is the bus
    /// master; the spec then has no emulated IA (and no stimuli).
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
    /// A native board: the board's own logic (`board-logic`'s state machine, the code its
    /// image runs) built for the host and run on the rig's virtual clock, no QEMU: what a team
    /// uses to try many runs fast (QEMU is what tests the images). It sees the same lines as a
    /// QEMU board (the bus, its AX-12 bus, its I/O link) and answers `answer_delay_us` after
    /// each question's end: the processing time its image takes on the chip, declared, since
    /// a native board has no instruction count to take it from.
    Native {
        /// Node name.
        name: String,
        /// Which board's logic: `mf` (a multi-function board), `power` (the power board) or
        /// `ia` (the IA board's bus master, as its image runs it: the spec then has no emulated
        /// IA).
        board: String,
        /// Bus address (MF: its address switches, 1..=15; power: 16, fixed; IA: 0).
        address: u8,
        /// How long after the end of a question addressed to it the board starts its answer
        /// (µs). Required (the spec is refused without it): there is no default a run could
        /// silently depend on.
        answer_delay_us: Option<u64>,
    },
    /// The emulated IA board: the firmware's bus master (`board_logic::master`) with the
    /// scenario's stimuli.
    EmulatedIa {
        /// Node name.
        name: String,
        /// The boards it expects, polled in this order once per cycle.
        poll: Vec<u8>,
        /// The poll cycle, ms: every board of `poll` is polled once per cycle, in turn (each
        /// poll once the previous exchange is over and the bus has been silent for the
        /// protocol's inter-frame silence), then the bus stays silent until the next cycle.
        /// Default: the protocol's `POLL_CYCLE_US` (10 ms).
        #[serde(default = "default_poll_period")]
        poll_period_ms: u64,
        /// The answer window, ms: a board must start answering this long after the end of
        /// the question, else it is a timeout (after the protocol's `ABSENT_AFTER_TIMEOUTS`
        /// in a row the board is reported absent). Default: the protocol's 1 ms.
        #[serde(default = "default_answer_timeout")]
        answer_timeout_ms: u64,
        /// Frames a polled board may answer with (`Poll::budget`). Default: the protocol's
        /// `MAX_POLL_BUDGET` (8).
        #[serde(default = "default_poll_budget")]
        poll_budget: u8,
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
    u64::from(bus_protocol::timing::POLL_CYCLE_US) / 1000
}

fn default_poll_budget() -> u8 {
    bus_protocol::timing::MAX_POLL_BUDGET
}

fn default_answer_timeout() -> u64 {
    // The protocol's answer window (1 ms).
    u64::from(bus_protocol::timing::ANSWER_WINDOW_US) / 1000
}

/// The boards whose logic can run natively ([`NodeSpec::Native`]'s `board`).
pub const NATIVE_BOARDS: [&str; 3] = ["mf", "power", "ia"];

impl NodeSpec {
    /// The node's name.
    pub fn name(&self) -> &str {
        match self {
            NodeSpec::Qemu { name, .. }
            | NodeSpec::Native { name, .. }
            | NodeSpec::EmulatedIa { name, .. } => name,
        }
    }

    /// A board of the lockstep (QEMU or native), with the straps it reads: (name, address,
    /// jumpers); `None` for the emulated IA.
    pub fn board(&self) -> Option<(&str, u8, u8)> {
        match self {
            NodeSpec::Qemu {
                name,
                address,
                jumpers,
                ..
            } => Some((name, *address, *jumpers)),
            NodeSpec::Native { name, address, .. } => Some((name, *address, 0)),
            NodeSpec::EmulatedIa { .. } => None,
        }
    }
}

/// A servo of the plant, by global ID.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ServoSpec {
    /// Global servo ID (board × 10 + local, [`ServoSpec::board`]).
    pub id: u8,
    /// PWM hobby servo or AX-12.
    #[serde(rename = "type")]
    pub kind: ServoKind,
    /// Start position, in the servo's destination units (PWM: 0.1 µs pulse; AX-12: 0-1023).
    pub initial: u16,
}

impl ServoSpec {
    /// The bus address of the board the servo hangs on (its ID's tens).
    pub fn board(&self) -> u8 {
        self.id / 10
    }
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
    /// `Goto` to the board driving the chassis.
    pub goto: Option<GotoSpec>,
    /// `RotateTo`.
    pub rotate_to: Option<RotateSpec>,
    /// `MoveStraight`.
    pub move_straight: Option<StraightSpec>,
    /// `Stop` (unicast).
    pub stop: Option<StopSpec>,
    /// `SetSpeedLimits`.
    pub set_speed_limits: Option<SpeedLimitsSpec>,
    /// `SetPower` to the power board.
    pub set_power: Option<SetPowerSpec>,
}

/// A `SetPower` order: `set_power = { on = true }`.
#[derive(Debug, Clone, Copy, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SetPowerSpec {
    /// Turn the MOSFET on (`true`) or off.
    pub on: bool,
}

impl Stimulus {
    /// The motion order, if this stimulus is one.
    pub fn motion(&self) -> Option<MotionOrder> {
        self.goto
            .map(MotionOrder::Goto)
            .or(self.rotate_to.map(MotionOrder::Rotate))
            .or(self.move_straight.map(MotionOrder::Straight))
            .or(self.stop.map(MotionOrder::Stop))
            .or(self.set_speed_limits.map(MotionOrder::SpeedLimits))
    }

    /// How many of the order kinds this stimulus gives (exactly one is valid).
    fn kinds(&self) -> usize {
        [
            self.move_servos.is_some(),
            self.raw.is_some(),
            self.goto.is_some(),
            self.rotate_to.is_some(),
            self.move_straight.is_some(),
            self.stop.is_some(),
            self.set_speed_limits.is_some(),
            self.set_power.is_some(),
        ]
        .iter()
        .filter(|&&k| k)
        .count()
    }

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
    /// A board keeps answering the bus master: from its first answer to the end of the run,
    /// never more than `max_gap_ms` without an answer on the wire (fails if the master stops
    /// polling it, or it stops answering).
    Polled {
        /// The board.
        node: String,
        /// Longest time without an answer, ms.
        max_gap_ms: f64,
    },
    /// Every `goto`, `rotate_to` and `move_straight` stimulus of the chassis's board arrives
    /// (`MotionStatus Arrived` before the next order): the board's odometry ends within
    /// `final_mm` of the target; the ground truth passes the target by at most
    /// `overshoot_mm`; the time from the order to the arrival is within `time_pct` of the
    /// trapezoid's theoretical time (rotation, then distance, at `motion::Config::DEFAULT`'s
    /// limits); ground truth and odometry agree within `truth_vs_odometry_mm` at each
    /// arrival.
    Motion {
        /// Odometry to target at arrival, mm.
        #[serde(default = "default_final_mm")]
        final_mm: f64,
        /// Ground truth past the target along the leg, mm.
        #[serde(default = "default_overshoot_mm")]
        overshoot_mm: f64,
        /// Arrival time against the trapezoid's, percent.
        #[serde(default = "default_time_pct")]
        time_pct: f64,
        /// Ground truth against odometry at each arrival, mm.
        #[serde(default = "default_truth_mm")]
        truth_vs_odometry_mm: f64,
    },
    /// The board reports `MotionStatus Blocked` within `within_ms` of the chassis's first
    /// wall contact (or, without a wall contact, of the stuck encoder's start).
    Blocked {
        /// Longest delay, ms.
        #[serde(default = "default_blocked_ms")]
        within_ms: f64,
    },
    /// For `goto` stimulus `stimulus` whose target is behind the robot: it turns in place
    /// first, moving (ground truth) at most `max_mm` until its heading is within the
    /// controller's turn-in-place threshold of the target's bearing.
    TurnsInPlace {
        /// Index of the stimulus (0-based).
        stimulus: usize,
        /// Largest travel while turning, mm.
        #[serde(default = "default_turn_mm")]
        max_mm: f64,
    },
    /// The board refuses stimulus `stimulus` (a motion order) with `Nack OutOfRange`, and the
    /// refusal reaches the IA.
    Refused {
        /// Index of the stimulus (0-based).
        stimulus: usize,
    },
    /// The emergency stop (`[power] estop`): each press turns the power board's MOSFET off
    /// within `max_us` of the button (pin to pin, as the rig sees the board's I/O link), the
    /// bus master hears of it (a `BatteryReport` with the e-stop pressed, on the wire) within
    /// `reported_within_ms`, the MOSFET stays off until the button is released, and, with a
    /// chassis, the wheels stop.
    Estop {
        /// Button to MOSFET off, µs.
        #[serde(default = "default_estop_us")]
        max_us: f64,
        /// Button to the report on the wire, ms.
        #[serde(default = "default_estop_report_ms")]
        reported_within_ms: f64,
    },
    /// Every `BatteryReport` on the wire gives the pack's voltage (the plant's, at the last
    /// ADC reading before it) within `tolerance_mv`.
    Battery {
        /// Largest difference, mV.
        #[serde(default = "default_battery_mv")]
        tolerance_mv: f64,
    },
    /// The match (`[match]`), as the referee judges it from the ground truth and the pins
    /// (`crate::referee`): the IA's running LED within `start_within_ms` of the jack, the
    /// robot out of its start zone within `leave_start_within_ms`, nothing moving more than
    /// `still_mm` after the jack + 90 s, the ended LED by then (with the fault LED when
    /// `end_on_fault`), at most `max_contacts` contacts with an opponent, a score of at least
    /// `min_score` (the referee's rules file), and with `score_agrees` the IA's own score equal
    /// to the referee's.
    Match {
        /// ms.
        #[serde(default = "default_start_within_ms")]
        start_within_ms: f64,
        /// ms.
        #[serde(default = "default_leave_start_ms")]
        leave_start_within_ms: f64,
        /// mm.
        #[serde(default = "default_still_mm")]
        still_mm: f64,
        /// Contacts.
        #[serde(default)]
        max_contacts: usize,
        /// Ends on an e-stop or a lost board.
        #[serde(default)]
        end_on_fault: bool,
        /// Points.
        #[serde(default)]
        min_score: u32,
        /// The IA's score equals the referee's.
        #[serde(default)]
        score_agrees: bool,
    },
}

fn default_start_within_ms() -> f64 {
    100.0
}
fn default_leave_start_ms() -> f64 {
    10_000.0
}
fn default_still_mm() -> f64 {
    2.0
}

impl Expectation {
    /// The referee's expectation, for a `kind = "match"`.
    pub fn match_expect(&self) -> Option<crate::referee::MatchExpect> {
        match *self {
            Expectation::Match {
                start_within_ms,
                leave_start_within_ms,
                still_mm,
                max_contacts,
                end_on_fault,
                min_score,
                score_agrees,
            } => Some(crate::referee::MatchExpect {
                start_within_ms,
                leave_start_within_ms,
                still_mm,
                max_contacts,
                end_on_fault,
                min_score,
                score_agrees,
            }),
            _ => None,
        }
    }
}

fn default_estop_us() -> f64 {
    1000.0
}
fn default_estop_report_ms() -> f64 {
    20.0
}
fn default_battery_mv() -> f64 {
    50.0
}

fn default_final_mm() -> f64 {
    1.0
}
fn default_overshoot_mm() -> f64 {
    5.0
}
fn default_time_pct() -> f64 {
    10.0
}
fn default_truth_mm() -> f64 {
    2.0
}
fn default_turn_mm() -> f64 {
    5.0
}
fn default_blocked_ms() -> f64 {
    200.0
}

fn default_position_tolerance() -> u16 {
    5
}

/// Why a spec file cannot be used: the rig's one file error (`file:line:column: ...`).
pub type SpecError = crate::file_error::FileError;

impl Scenario {
    /// The servos some stimulus moves (global IDs, in order, repeats kept).
    pub fn moved_servos(&self) -> Vec<u8> {
        self.stimuli
            .iter()
            .filter_map(|s| s.move_servos.as_ref())
            .flat_map(|mv| mv.servos.iter().map(|e| e[0] as u8))
            .collect()
    }

    /// Reads and checks a scenario file.
    pub fn load(path: &Path) -> Result<Scenario, SpecError> {
        let text = SpecError::read("scenario", path)?;
        Scenario::parse(&text, path)
    }

    /// Parses scenario text; `path` names it in errors.
    pub fn parse(text: &str, path: &Path) -> Result<Scenario, SpecError> {
        let scenario: Scenario = SpecError::toml(text, path)?;
        // The text parsed into `Scenario`, so it parses into the lenient span view too; if it
        // somehow did not, errors point at the file's start.
        let spans: Spans = toml::from_str(text).unwrap_or_default();
        scenario
            .check(&spans)
            .map_err(|(at, message)| SpecError::inconsistent(path, text, at, message))?;
        let mut scenario = scenario;
        scenario.source = text.to_string();
        scenario.warnings = scenario
            .doubts(&spans)
            .into_iter()
            .map(|(at, message)| {
                let (line, column) = line_col(text, at);
                format!("{}:{line}:{column}: {message}", path.display())
            })
            .collect();
        Ok(scenario)
    }

    /// The bus addresses of the boards (QEMU and native).
    fn qemu_addresses(&self) -> Vec<u8> {
        self.nodes
            .iter()
            .filter_map(|n| n.board().map(|(_, address, _)| address))
            .collect()
    }

    /// What a valid scenario states that the boards cannot make true, with the byte offset of
    /// the entry: a PWM servo on a QEMU MF board whose `initial` pulse is not the one the MF
    /// firmware assumes before its first move (it ramps from there, so the real servo jumps
    /// to it at the first order and arrives early).
    fn doubts(&self, spans: &Spans) -> Vec<(usize, String)> {
        let start = board_logic::mf::MfConfig::DEFAULT.pwm_start_pulse;
        let qemu_boards = self.qemu_addresses();
        let mut doubts = Vec::new();
        for (i, servo) in self.servos.iter().enumerate() {
            let (board, local) = (servo.id / 10, usize::from(servo.id % 10));
            if servo.kind != ServoKind::Pwm || !qemu_boards.contains(&board) {
                continue;
            }
            let Some(&assumed) = start.get(local) else {
                continue;
            };
            if servo.initial != assumed {
                doubts.push((
                    spans.servo_initial(i),
                    format!(
                        "servo {}: `initial = {}`, but the MF firmware drives PWM output {local} \
                         from {assumed} at its first move (MfConfig::pwm_start_pulse): the servo \
                         jumps to {assumed} at the first order and its arrival time cannot hold; \
                         set `initial = {assumed}`",
                        servo.id, servo.initial
                    ),
                ));
            }
        }
        doubts
    }

    /// Every rule a parsed scenario must follow; the error carries the byte offset of the
    /// offending entry in the text.
    fn check(&self, spans: &Spans) -> Result<(), (usize, String)> {
        use bus_protocol::instructions::{MoveServos, MAX_MOVE_SERVOS};
        use bus_protocol::GlobalServoId;

        for (i, pair) in self.stimuli.windows(2).enumerate() {
            if pair[1].at_ms < pair[0].at_ms {
                return Err((
                    spans.stimulus_at_ms(i + 1),
                    format!(
                        "stimulus {} (at_ms = {}) comes before stimulus {i} (at_ms = {}): list stimuli in time order",
                        i + 1,
                        pair[1].at_ms,
                        pair[0].at_ms
                    ),
                ));
            }
        }
        let qemu = self.qemu_addresses();
        if let Some(c) = &self.chassis {
            if let Some((field, message)) = c.problem(&qemu) {
                return Err((spans.chassis_field(field), message));
            }
        }
        if let Some(p) = &self.power {
            if let Some((field, message)) = p.problem(&qemu) {
                return Err((spans.power_field(field), message));
            }
        }
        if let Some(m) = &self.r#match {
            let has_ia = self.nodes.iter().any(|n| {
                matches!(n, NodeSpec::Qemu { firmware, address: 0, .. } if firmware == "ia")
                    || matches!(n, NodeSpec::Native { board, address: 0, .. } if board == "ia")
            });
            if let Some((field, message)) = m.problem(has_ia) {
                return Err((spans.match_field(field), message));
            }
        }
        for (i, stim) in self.stimuli.iter().enumerate() {
            if stim.kinds() != 1 {
                return Err((
                    spans.stimulus(i),
                    format!(
                        "stimulus {i}: give exactly one of `move_servos`, `raw`, `goto`, `rotate_to`, `move_straight`, `stop`, `set_speed_limits` or `set_power`"
                    ),
                ));
            }
            if stim.set_power.is_some() {
                if self.power.is_none() {
                    return Err((
                        spans.stimulus(i),
                        format!("stimulus {i}: set_power goes to the power board, and this scenario has no [power] table"),
                    ));
                }
                continue;
            }
            if let Some(order) = stim.motion() {
                if let Some((field, message)) = order_problem(&order, self.chassis.as_ref()) {
                    return Err((
                        spans.stimulus_order_field(i, field),
                        format!("stimulus {i}: {message}"),
                    ));
                }
                continue;
            }
            match (&stim.move_servos, &stim.raw) {
                (Some(mv), None) => {
                    if mv.servos.len() > MAX_MOVE_SERVOS {
                        return Err((
                            spans.move_entry(i, MAX_MOVE_SERVOS),
                            format!(
                                "stimulus {i}: move_servos lists {} servos, but a MoveServos holds at most {MAX_MOVE_SERVOS} servos (split the order)",
                                mv.servos.len()
                            ),
                        ));
                    }
                    for (k, entry) in mv.servos.iter().enumerate() {
                        let valid = u8::try_from(entry[0])
                            .ok()
                            .and_then(|id| GlobalServoId::new(id).ok());
                        if valid.is_none() {
                            return Err((
                                spans.move_entry(i, k),
                                format!(
                                    "stimulus {i}: servo {} is not a global servo id (board × 10 + local, {} to {})",
                                    entry[0],
                                    GlobalServoId::MIN,
                                    GlobalServoId::MAX
                                ),
                            ));
                        }
                        let servo = self.servos.iter().find(|s| u16::from(s.id) == entry[0]);
                        if let Some(s) = servo.filter(|s| s.kind == ServoKind::Ax12) {
                            if entry[1] > AX12_MAX_POSITION {
                                return Err((
                                    spans.move_entry(i, k),
                                    format!(
                                        "stimulus {i}: servo {} is an AX-12, whose positions are 0 to {AX12_MAX_POSITION}; destination {} cannot be reached",
                                        s.id, entry[1]
                                    ),
                                ));
                            }
                        }
                    }
                    // Whatever else the protocol's encoder refuses, refused now.
                    let entries: Vec<(u8, u16, u16)> =
                        mv.servos.iter().map(|e| (e[0] as u8, e[1], e[2])).collect();
                    if let Err(e) = MoveServos::new(mv.time_ms, &entries) {
                        return Err((
                            spans.stimulus(i),
                            format!("stimulus {i}: the MoveServos cannot be built: {e}"),
                        ));
                    }
                }
                (None, Some(_)) => {
                    if let Some(Err(e)) = stim.raw_bytes() {
                        return Err((spans.stimulus_raw(i), format!("stimulus {i}: {e}")));
                    }
                }
                _ => {
                    return Err((
                        spans.stimulus(i),
                        format!(
                            "stimulus {i}: give exactly one of `move_servos = {{ ... }}` or `raw = \"..\"`"
                        ),
                    ))
                }
            }
        }
        let has_ia = self
            .nodes
            .iter()
            .any(|n| matches!(n, NodeSpec::EmulatedIa { .. }));
        if !has_ia && !self.stimuli.is_empty() {
            return Err((
                spans.stimulus(0),
                "stimuli are sent by the emulated IA, and this topology has none (add a node with kind = \"emulated-ia\", or drop the stimuli)".to_string(),
            ));
        }
        let masters = self
            .nodes
            .iter()
            .filter(|n| match n {
                NodeSpec::EmulatedIa { .. } => true,
                NodeSpec::Qemu { address, .. } => *address == bus_protocol::Address::IA.raw(),
                NodeSpec::Native { board, .. } => board == "ia",
            })
            .count();
        if masters > 1 {
            return Err((
                spans.node_name(0),
                format!("{masters} bus masters (emulated IA nodes, QEMU boards at address 0, native ia boards): only one node may be the IA"),
            ));
        }
        for (i, node) in self.nodes.iter().enumerate() {
            if let NodeSpec::Native {
                name,
                board,
                address,
                answer_delay_us,
            } = node
            {
                let problem = if !NATIVE_BOARDS.contains(&board.as_str()) {
                    Some(format!(
                        "node {name}: board = \"{board}\": the rig runs natively {}",
                        NATIVE_BOARDS.map(|b| format!("`{b}`")).join(", ")
                    ))
                } else if board == "mf" && bus_protocol::Address::multi_function(*address).is_err()
                {
                    Some(format!("node {name}: address = {address}: a native mf board's address is its address switches, 1 to 15"))
                } else if board == "ia" && *address != bus_protocol::Address::IA.raw() {
                    Some(format!(
                        "node {name}: address = {address}: the IA board's address is 0"
                    ))
                } else if board == "power" && *address != bus_protocol::Address::POWER.raw() {
                    Some(format!(
                        "node {name}: address = {address}: the power board's address is fixed, {}",
                        bus_protocol::Address::POWER.raw()
                    ))
                } else if answer_delay_us.is_none() {
                    Some(format!("node {name}: a native board needs `answer_delay_us`, how long after a question's end it starts its answer (µs): what its image takes on the chip (the seed's MF image: about 20)"))
                } else {
                    None
                };
                if let Some(message) = problem {
                    return Err((spans.node_name(i), message));
                }
            }
            if let NodeSpec::EmulatedIa { poll_budget, .. } = node {
                if !(1..=bus_protocol::timing::MAX_POLL_BUDGET).contains(poll_budget) {
                    return Err((
                        spans.node_name(i),
                        format!(
                            "poll_budget = {poll_budget}: a Poll grants 1 to {} frames",
                            bus_protocol::timing::MAX_POLL_BUDGET
                        ),
                    ));
                }
            }
        }
        let mut names = std::collections::HashSet::new();
        for (i, node) in self.nodes.iter().enumerate() {
            if !names.insert(node.name()) {
                return Err((
                    spans.node_name(i),
                    format!(
                        "node name {:?} is used twice: each node needs its own name",
                        node.name()
                    ),
                ));
            }
        }
        let boards = self.qemu_addresses();
        for (i, servo) in self.servos.iter().enumerate() {
            if self.servos[..i].iter().any(|s| s.id == servo.id) {
                return Err((
                    spans.servo_id(i),
                    format!("servo {} is listed twice in the plant", servo.id),
                ));
            }
            let id = GlobalServoId::new(servo.id)
                .map_err(|e| (spans.servo_id(i), format!("servo {}: {e}", servo.id)))?;
            if !boards.contains(&id.board().raw()) {
                return Err((
                    spans.servo_id(i),
                    format!(
                        "servo {} belongs to board {} which is not in the topology (nodes have addresses {boards:?})",
                        servo.id,
                        id.board().raw()
                    ),
                ));
            }
            let is_ax12 = servo.id % 10 >= 6;
            if is_ax12 != (servo.kind == ServoKind::Ax12) {
                return Err((
                    spans.servo(i),
                    format!(
                        "servo {}: local id {} is {}, but the spec says {:?}",
                        servo.id,
                        servo.id % 10,
                        if is_ax12 {
                            "an AX-12 (6-9)"
                        } else {
                            "a PWM servo (0-5)"
                        },
                        servo.kind
                    ),
                ));
            }
        }
        for (i, exp) in self.expectations.iter().enumerate() {
            match exp {
                Expectation::Arrival { stimulus, .. } => {
                    let Some(stim) = self.stimuli.get(*stimulus) else {
                        return Err((
                            spans.expect_stimulus(i),
                            format!(
                                "expectation {i}: stimulus {stimulus} does not exist ({} stimuli, numbered from 0)",
                                self.stimuli.len()
                            ),
                        ));
                    };
                    let Some(mv) = &stim.move_servos else {
                        return Err((
                            spans.expect_stimulus(i),
                            format!(
                                "expectation {i}: stimulus {stimulus} is `raw`; an arrival is checked on a `move_servos` stimulus"
                            ),
                        ));
                    };
                    if let Some(entry) = mv
                        .servos
                        .iter()
                        .find(|e| !self.servos.iter().any(|s| u16::from(s.id) == e[0]))
                    {
                        return Err((
                            spans.expect_stimulus(i),
                            format!(
                                "expectation {i}: stimulus {stimulus} moves servo {}, which is not in the plant (add a [[servo]] with id = {})",
                                entry[0], entry[0]
                            ),
                        ));
                    }
                }
                Expectation::Motion { .. } | Expectation::Blocked { .. }
                    if self.chassis.is_none() =>
                {
                    return Err((
                        spans.expect(i),
                        format!("expectation {i}: motion is checked on a [chassis], and this scenario has none"),
                    ))
                }
                Expectation::TurnsInPlace { stimulus, .. }
                    if !matches!(
                        self.stimuli.get(*stimulus).and_then(|s| s.motion()),
                        Some(MotionOrder::Goto(_))
                    ) =>
                {
                    return Err((
                        spans.expect_stimulus(i),
                        format!("expectation {i}: stimulus {stimulus} is not a `goto`"),
                    ));
                }
                Expectation::Refused { stimulus }
                    if self.stimuli.get(*stimulus).and_then(|s| s.motion()).is_none() =>
                {
                    return Err((
                        spans.expect_stimulus(i),
                        format!("expectation {i}: stimulus {stimulus} is not a motion order"),
                    ));
                }
                Expectation::Match { .. } if self.r#match.is_none() || self.chassis.is_none() => {
                    return Err((
                        spans.expect(i),
                        format!("expectation {i}: the match is judged from a [match] table and a [chassis], and this scenario lacks one"),
                    ));
                }
                Expectation::Estop { .. } | Expectation::Battery { .. }
                    if self.power.is_none() =>
                {
                    return Err((
                        spans.expect_node(i),
                        format!("expectation {i}: the power board is checked against a [power] table, and this scenario has none"),
                    ))
                }
                Expectation::Latency { node, .. } | Expectation::Polled { node, .. }
                    if !names.contains(node.as_str()) =>
                {
                    return Err((
                        spans.expect_node(i),
                        format!("expectation {i}: no node named {node:?}"),
                    ))
                }
                _ => {}
            }
        }
        Ok(())
    }
}

/// Largest AX-12 goal position (300°).
const AX12_MAX_POSITION: u16 = 1023;

/// Where the entries of a scenario are in its text: a second, lenient parse that keeps spans
/// (only the fields errors point at; everything else ignored).
#[derive(Debug, Default, Deserialize)]
struct Spans {
    #[serde(default, rename = "node")]
    nodes: Vec<toml::Spanned<EntrySpans>>,
    #[serde(default, rename = "servo")]
    servos: Vec<toml::Spanned<EntrySpans>>,
    #[serde(default, rename = "stimulus")]
    stimuli: Vec<toml::Spanned<StimulusSpans>>,
    #[serde(default, rename = "expect")]
    expectations: Vec<toml::Spanned<EntrySpans>>,
    chassis: Option<toml::Spanned<FieldSpans>>,
    power: Option<toml::Spanned<PowerSpans>>,
    #[serde(rename = "match")]
    r#match: Option<toml::Spanned<MatchSpans>>,
}

/// The fields match errors point at.
#[derive(Debug, Default, Deserialize)]
struct MatchSpans {
    strategy_pot: At,
    jack_pulled_ms: At,
    presses: At,
    opponent: At,
}

/// The fields power errors point at.
#[derive(Debug, Default, Deserialize)]
struct PowerSpans {
    board: At,
    battery_mv: At,
    divider_bottom_ohm: At,
    estop: At,
}

/// The fields motion errors point at (of `[chassis]` or of a motion order's table).
#[derive(Debug, Default, Deserialize)]
struct FieldSpans {
    board: At,
    x_mm: At,
    y_mm: At,
    theta_mrad: At,
    counts_per_rev: At,
    slip: At,
    linear_mm_s: At,
    angular_mrad_s: At,
}

impl FieldSpans {
    fn get(&self, field: &str) -> &At {
        match field {
            "board" => &self.board,
            "x_mm" => &self.x_mm,
            "y_mm" => &self.y_mm,
            "theta_mrad" => &self.theta_mrad,
            "counts_per_rev" => &self.counts_per_rev,
            "slip" => &self.slip,
            "linear_mm_s" => &self.linear_mm_s,
            _ => &self.angular_mrad_s,
        }
    }
}

type At = Option<toml::Spanned<serde::de::IgnoredAny>>;

#[derive(Debug, Default, Deserialize)]
struct EntrySpans {
    name: At,
    id: At,
    initial: At,
    stimulus: At,
    node: At,
}

#[derive(Debug, Default, Deserialize)]
struct StimulusSpans {
    at_ms: At,
    raw: At,
    move_servos: Option<toml::Spanned<MoveSpans>>,
    goto: Option<toml::Spanned<FieldSpans>>,
    rotate_to: Option<toml::Spanned<FieldSpans>>,
    move_straight: Option<toml::Spanned<FieldSpans>>,
    stop: Option<toml::Spanned<FieldSpans>>,
    set_speed_limits: Option<toml::Spanned<FieldSpans>>,
}

#[derive(Debug, Default, Deserialize)]
struct MoveSpans {
    servos: Option<toml::Spanned<Vec<toml::Spanned<serde::de::IgnoredAny>>>>,
}

fn start_of<T>(s: Option<&toml::Spanned<T>>) -> Option<usize> {
    s.map(|s| s.span().start)
}

impl Spans {
    fn entry<'a>(
        list: &'a [toml::Spanned<EntrySpans>],
        i: usize,
        field: impl Fn(&'a EntrySpans) -> &'a At,
    ) -> usize {
        let e = list.get(i);
        start_of(e.and_then(|e| field(e.get_ref()).as_ref()))
            .or(start_of(e))
            .unwrap_or(0)
    }
    fn node_name(&self, i: usize) -> usize {
        Spans::entry(&self.nodes, i, |e| &e.name)
    }
    fn servo(&self, i: usize) -> usize {
        start_of(self.servos.get(i)).unwrap_or(0)
    }
    fn servo_id(&self, i: usize) -> usize {
        Spans::entry(&self.servos, i, |e| &e.id)
    }
    fn servo_initial(&self, i: usize) -> usize {
        Spans::entry(&self.servos, i, |e| &e.initial)
    }
    fn expect_stimulus(&self, i: usize) -> usize {
        Spans::entry(&self.expectations, i, |e| &e.stimulus)
    }
    fn expect_node(&self, i: usize) -> usize {
        Spans::entry(&self.expectations, i, |e| &e.node)
    }
    fn expect(&self, i: usize) -> usize {
        start_of(self.expectations.get(i)).unwrap_or(0)
    }
    /// Field `field` of the `[power]` table (else the table).
    fn power_field(&self, field: &str) -> usize {
        let Some(p) = &self.power else { return 0 };
        let f = p.get_ref();
        let at = match field {
            "board" => &f.board,
            "battery_mv" => &f.battery_mv,
            "divider_bottom_ohm" => &f.divider_bottom_ohm,
            _ => &f.estop,
        };
        start_of(at.as_ref()).unwrap_or(p.span().start)
    }

    /// Field `field` of the `[match]` table (else the table).
    fn match_field(&self, field: &str) -> usize {
        let Some(m) = &self.r#match else { return 0 };
        let f = m.get_ref();
        let at = match field {
            "strategy_pot" => &f.strategy_pot,
            "jack_pulled_ms" => &f.jack_pulled_ms,
            "presses" => &f.presses,
            "opponent" => &f.opponent,
            _ => &None,
        };
        start_of(at.as_ref()).unwrap_or(m.span().start)
    }

    /// Field `field` of the `[chassis]` table (else the table).
    fn chassis_field(&self, field: &str) -> usize {
        let Some(c) = &self.chassis else { return 0 };
        start_of(c.get_ref().get(field).as_ref()).unwrap_or(c.span().start)
    }
    /// The motion order table of stimulus `i` (its field `field` is what is wrong).
    fn stimulus_order_field(&self, i: usize, field: &str) -> usize {
        let Some(s) = self.stimuli.get(i) else {
            return 0;
        };
        let s = s.get_ref();
        [
            &s.goto,
            &s.rotate_to,
            &s.move_straight,
            &s.stop,
            &s.set_speed_limits,
        ]
        .into_iter()
        .find_map(|t| {
            t.as_ref()
                .map(|t| start_of(t.get_ref().get(field).as_ref()).unwrap_or(t.span().start))
        })
        .unwrap_or(self.stimulus(i))
    }
    fn stimulus(&self, i: usize) -> usize {
        start_of(self.stimuli.get(i)).unwrap_or(0)
    }
    fn stimulus_at_ms(&self, i: usize) -> usize {
        let s = self.stimuli.get(i);
        start_of(s.and_then(|s| s.get_ref().at_ms.as_ref())).unwrap_or(self.stimulus(i))
    }
    fn stimulus_raw(&self, i: usize) -> usize {
        let s = self.stimuli.get(i);
        start_of(s.and_then(|s| s.get_ref().raw.as_ref())).unwrap_or(self.stimulus(i))
    }
    /// Entry `k` of stimulus `i`'s `move_servos.servos` (else the array, else the stimulus).
    fn move_entry(&self, i: usize, k: usize) -> usize {
        let servos = self
            .stimuli
            .get(i)
            .and_then(|s| s.get_ref().move_servos.as_ref())
            .and_then(|m| m.get_ref().servos.as_ref());
        start_of(servos.and_then(|a| a.get_ref().get(k)))
            .or(start_of(servos))
            .unwrap_or(self.stimulus(i))
    }
}

pub use crate::file_error::line_col;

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

    const QEMU_IA: &str =
        "[[node]]\nkind = \"qemu\"\nname = \"ia\"\nfirmware = \"ia\"\naddress = 0\n";
    const EMULATED_IA: &str = "[[node]]\nkind = \"emulated-ia\"\nname = \"master\"\npoll = [1]\n";

    #[test]
    fn the_ia_image_as_master_needs_no_emulated_ia_but_then_has_no_stimuli() {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../specs/ia-master.toml");
        let s = Scenario::load(&path).expect("parses");
        assert!(s
            .nodes
            .iter()
            .all(|n| !matches!(n, NodeSpec::EmulatedIa { .. })));
        let e = err(&format!(
            "name = \"x\"\nduration_ms = 5\n{QEMU_IA}[[stimulus]]\nat_ms = 1\nraw = \"00\"\n"
        ));
        assert!(e.contains("stimuli are sent by the emulated IA"), "{e}");
    }

    #[test]
    fn one_bus_master_only() {
        let e = err(&format!(
            "name = \"x\"\nduration_ms = 5\n{EMULATED_IA}{QEMU_IA}"
        ));
        assert!(e.contains("2 bus masters"), "{e}");
    }

    #[test]
    fn the_poll_budget_is_the_protocols() {
        let text = format!("name = \"x\"\nduration_ms = 5\n{EMULATED_IA}");
        let s = Scenario::parse(&text, Path::new("x.toml")).unwrap();
        let NodeSpec::EmulatedIa {
            poll_budget,
            poll_period_ms,
            answer_timeout_ms,
            ..
        } = &s.nodes[0]
        else {
            panic!()
        };
        assert_eq!(
            (*poll_budget, *poll_period_ms, *answer_timeout_ms),
            (8, 10, 1)
        );
        let e = err(&format!("{text}poll_budget = 9\n"));
        assert!(e.contains("poll_budget = 9"), "{e}");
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

    const MOTION_HEAD: &str = concat!(
        "name = \"x\"\nduration_ms = 5\n",
        "[[node]]\nkind = \"emulated-ia\"\nname = \"ia\"\npoll = [1]\n",
        "[[node]]\nkind = \"qemu\"\nname = \"mf1\"\nfirmware = \"mf\"\naddress = 1\n",
    );

    #[test]
    fn the_motion_scenarios_parse() {
        for name in [
            "goto-square",
            "goto-uturn",
            "goto-wall",
            "goto-stuck-encoder",
        ] {
            let path = Path::new(env!("CARGO_MANIFEST_DIR"))
                .join("../../specs")
                .join(format!("{name}.toml"));
            let s = Scenario::load(&path).unwrap_or_else(|e| panic!("{e}"));
            assert!(s.chassis.is_some(), "{name}");
            assert!(s.stimuli.iter().all(|st| st.motion().is_some()), "{name}");
        }
    }

    #[test]
    fn nonsense_chassis_fields_are_refused_naming_file_line_and_field() {
        for (field, value, expected) in [
            ("slip", "1.5", "slip = 1.5"),
            ("slip", "-0.1", "slip = -0.1"),
            ("counts_per_rev", "0", "counts_per_rev = 0"),
            ("x_mm", "100", "x_mm = 100"),
            ("y_mm", "1900", "y_mm = 1900"),
            ("theta_mrad", "4000", "theta_mrad = 4000"),
            ("board", "3", "board = 3"),
        ] {
            let mut chassis = std::collections::BTreeMap::from([
                ("board", "1"),
                ("x_mm", "1000"),
                ("y_mm", "700"),
            ]);
            chassis.insert(field, value);
            let body: String = chassis
                .iter()
                .map(|(k, v)| format!("{k} = {v}\n"))
                .collect();
            let text = format!("{MOTION_HEAD}[chassis]\n{body}");
            let e = err(&text);
            let line = text
                .lines()
                .position(|l| l.starts_with(&format!("{field} =")))
                .unwrap()
                + 1;
            assert!(
                e.starts_with(&format!("specs/bad.toml:{line}:"))
                    && e.contains(&format!(": chassis: {expected}")),
                "{field}: {e}"
            );
        }
    }

    #[test]
    fn nonsense_motion_orders_are_refused_naming_the_field() {
        let chassis = "[chassis]\nboard = 1\nx_mm = 1000\ny_mm = 700\n";
        let e = err(&format!(
            "{MOTION_HEAD}{chassis}[[stimulus]]\nat_ms = 1\nset_speed_limits = {{ board = 1, linear_mm_s = 0, angular_mrad_s = 100 }}\n"
        ));
        assert!(
            e.starts_with("specs/bad.toml:18:") && e.contains("linear_mm_s = 0"),
            "{e}"
        );
        let e = err(&format!(
            "{MOTION_HEAD}{chassis}[[stimulus]]\nat_ms = 1\nrotate_to = {{ board = 1, theta_mrad = -4000 }}\n"
        ));
        assert!(e.contains("theta_mrad = -4000"), "{e}");
        let e = err(&format!(
            "{MOTION_HEAD}{chassis}[[stimulus]]\nat_ms = 1\ngoto = {{ board = 2, x_mm = 1, y_mm = 1 }}\n"
        ));
        assert!(e.contains("board = 2") && e.contains("board 1"), "{e}");
        let e = err(&format!(
            "{MOTION_HEAD}[[stimulus]]\nat_ms = 1\ngoto = {{ board = 1, x_mm = 1, y_mm = 1 }}\n"
        ));
        assert!(e.contains("there is none"), "no chassis: {e}");
        let e = err(&format!(
            "{MOTION_HEAD}{chassis}[[stimulus]]\nat_ms = 1\nstop = {{ board = 1 }}\nraw = \"00\"\n"
        ));
        assert!(e.contains("exactly one of"), "{e}");
        let e = err(&format!("{MOTION_HEAD}[[expect]]\nkind = \"motion\"\n"));
        assert!(e.contains("has none"), "{e}");
    }
}
