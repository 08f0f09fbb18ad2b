//! The match figures of `report.json` (`match`): what the rig's referee judged from the
//! plant's ground truth and the pins (the start, the end, the start zone left, the contacts,
//! where the game elements are at the end and the score its own rules file gives), beside
//! what the IA board logged about itself (its actions and its own score: a cross-check).
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

/// A match, as the referee saw it. Times are ns of run time.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(default)]
pub struct Match {
    /// The rules file the referee scored with (its `name`).
    pub rules: String,
    /// The colour played (`yellow`, `green`).
    pub colour: String,
    /// When the rig pulled the start jack.
    pub jack_pulled_ns: Option<u64>,
    /// When the IA board's "running" LED came on.
    pub started_ns: Option<u64>,
    /// When its "ended" LED came on.
    pub ended_ns: Option<u64>,
    /// The fault LED came on with it (an e-stop or a lost board ended the match).
    pub ended_on_fault: bool,
    /// Why the IA says the match ended (its log: `time`, `estop`, `board-lost (board N)`).
    pub end_reason: Option<String>,
    /// The last time the robot moved (ground truth: never more than 1 mm from its final
    /// position after this).
    pub stopped_at_ns: Option<u64>,
    /// How far the robot moved after the end of the match (the jack + 90 s, or 1 s after the
    /// ended LED for a match that ended early), mm.
    pub moved_after_end_mm: Option<f64>,
    /// When the robot's centre first left its start zone.
    pub left_start_zone_ns: Option<u64>,
    /// The referee's score (its rules file, where the elements are at the end).
    pub score: u32,
    /// The IA's own score (its log): a cross-check, not evidence.
    pub ia_score: Option<u32>,
    /// Each scoring element and what it gave.
    pub elements: Vec<Element>,
    /// Contacts between our robot and an opponent (centres closer than the two radii).
    pub contacts: Vec<Contact>,
    /// The closest the robot came to an opponent (centres), mm.
    pub closest_mm: Option<f64>,
    /// The strategy's CPU use as the IA image measures it about itself (its `cpu` lines, guest
    /// clock): a cross-check; a native board has none.
    pub ia_cpu: Option<IaCpu>,
    /// The IA's action log (selections, steps, interruptions, refusals), in order.
    pub actions: Vec<ActionLine>,
    /// The table as the replay draws it: its size, our start zone, the fixed obstacles.
    pub table: TableView,
    /// The poses the motion board reported on the wire (its odometry: what the IA knew).
    pub odometry: Vec<Pose>,
    /// The points the IA sent the motion board to (`Goto` on the wire): its planned path.
    pub targets: Vec<Pose>,
    /// The opponents' tracks as the rig played them (for the replay).
    pub opponents: Vec<Track>,
    /// The robot's ground truth, every 20 ms (for the replay).
    pub robot: Vec<Pose>,
}

/// A game element at the end of the match.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct Element {
    /// Its name in the rules file.
    pub name: String,
    /// `clapperboard`, `cup`, `stand`, `carpet`.
    pub kind: String,
    /// Where it is at the end (mm).
    pub x_mm: f64,
    /// Where it is at the end (mm).
    pub y_mm: f64,
    /// A clapperboard: closed.
    pub closed: bool,
    /// When the robot took it (closed it, for a clapperboard; laid it, for a carpet).
    pub moved_ns: Option<u64>,
    /// Points it gives.
    pub points: u32,
}

/// A contact with an opponent.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct Contact {
    /// The opponent.
    pub opponent: String,
    /// When it began.
    pub from_ns: u64,
    /// When it ended (or the run did).
    pub until_ns: u64,
    /// The closest the centres came, mm.
    pub closest_mm: f64,
}

/// A line of the IA's match log.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct ActionLine {
    /// When (the board's clock), ns.
    pub t_ns: u64,
    /// The action's name, if the line is about one.
    pub action: Option<String>,
    /// What happened: `selected`, `step-done`, `done`, `interrupted`, `refused`, `started`,
    /// `ended`, ...
    pub event: String,
    /// The rest of the line (`key=value ...`).
    pub detail: String,
}

/// An opponent's track.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct Track {
    /// Its name.
    pub name: String,
    /// Its radius, mm.
    pub radius_mm: f64,
    /// Where it was (absent: off the table).
    pub points: Vec<Pose>,
}

/// A position at a time.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct Pose {
    /// ns of run time.
    pub t_ns: u64,
    /// mm.
    pub x_mm: f64,
    /// mm.
    pub y_mm: f64,
}

/// The IA image's own account of its strategy ticks (the re-plan plus the selection), guest
/// clock.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct IaCpu {
    /// Ticks counted.
    pub ticks: u64,
    /// The longest tick, ns.
    pub worst_tick_ns: u64,
    /// The busiest second's share of the CPU in ticks, percent.
    pub busiest_share_pct: f64,
    /// The whole run's share, percent (ticks' time over the seconds reported).
    pub mean_share_pct: f64,
}

/// The table as the replay draws it, mm.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(default)]
pub struct TableView {
    /// Its size: x, y.
    pub size_mm: [f64; 2],
    /// Our start zone: x0, y0, x1, y1.
    pub start_zone: [f64; 4],
    /// The fixed obstacles (x0, y0, x1, y1 each), as the IA's map has them.
    pub obstacles: Vec<[f64; 4]>,
}
