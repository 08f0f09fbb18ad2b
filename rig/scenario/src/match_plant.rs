//! The IA board's surroundings in a match: its panel (the start jack, the colour switch, the
//! strategy potentiometer, the jumper, the buttons) as the `[match]` table sets and changes
//! it, the opponents moving along their scripted tracks as the beacon system reports them,
//! and the board's LEDs as it drives them. Played over the IA board's I/O link
//! (`run/link.rs`), on the run's virtual clock; times count from the boot.
//!
//! What is recorded is what the rig drove and saw on the pins: when the jack came out, the
//! LEDs' changes, and where each opponent really was (for the referee).
use crate::match_spec::MatchSpec;

/// Where each opponent is at one time (none: off the table), mm.
pub type Seen = Vec<Option<(f64, f64)>>;

/// What the match plant recorded. Times are ns of run time.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct MatchRecord {
    /// Each panel state sent: (time, panel).
    pub panel: Vec<(u64, io_link::Panel)>,
    /// The LEDs' changes: (time, bits).
    pub leds: Vec<(u64, u8)>,
    /// Opponents' positions at each beacon push: (time, [(x, y) or none per opponent]).
    pub opponents: Vec<(u64, Seen)>,
}

impl MatchRecord {
    /// When the jack came out (ns).
    pub fn jack_pulled_ns(&self) -> Option<u64> {
        self.panel
            .windows(2)
            .find(|w| w[0].1.jack_inserted && !w[1].1.jack_inserted)
            .map(|w| w[1].0)
    }

    /// When the LEDs first showed `bit` (ns).
    pub fn led_on_ns(&self, bit: u8) -> Option<u64> {
        self.leds
            .iter()
            .find(|(_, b)| b & (1 << bit) != 0 && *b != 0xFF)
            .map(|(t, _)| *t)
    }
}

/// The plant around the IA board.
pub struct MatchPlant {
    spec: MatchSpec,
    /// The next panel change to send (index in `spec.panel_changes()`).
    changes: Vec<u64>,
    next_change: usize,
    /// What happened.
    pub record: MatchRecord,
}

impl MatchPlant {
    /// The plant of `spec`.
    pub fn new(spec: MatchSpec) -> MatchPlant {
        let changes = spec.panel_changes();
        MatchPlant {
            spec,
            changes,
            next_change: 0,
            record: MatchRecord::default(),
        }
    }

    /// The spec played.
    pub fn spec(&self) -> &MatchSpec {
        &self.spec
    }

    /// The panel now (sent after the board's straps), recorded.
    pub fn panel_now(&mut self, now_ns: u64) -> io_link::Panel {
        let ms = now_ns / 1_000_000;
        while self.changes.get(self.next_change).is_some_and(|&c| c <= ms) {
            self.next_change += 1;
        }
        let p = self.spec.panel_at(ms);
        self.record.panel.push((now_ns, p));
        p
    }

    /// When the panel next changes (ns).
    pub fn next_change_ns(&self) -> Option<u64> {
        self.changes.get(self.next_change).map(|ms| ms * 1_000_000)
    }

    /// The panel if it changed by `now_ns` (recorded as changing now).
    pub fn take_change(&mut self, now_ns: u64) -> Option<io_link::Panel> {
        if self.next_change_ns().is_none_or(|t| t > now_ns) {
            return None;
        }
        Some(self.panel_now(now_ns))
    }

    /// Where the opponents are at `now_ns`, as the beacon reports them (recorded).
    pub fn beacon(&mut self, now_ns: u64) -> io_link::ToBoard {
        let t_ms = now_ns as f64 / 1e6;
        let seen: Seen = self.spec.opponents.iter().map(|o| o.at(t_ms)).collect();
        let mut positions = [(0i16, 0i16); io_link::MAX_BEACONS];
        let mut count = 0u8;
        for (x, y) in seen.iter().flatten().take(io_link::MAX_BEACONS) {
            positions[usize::from(count)] = (x.round() as i16, y.round() as i16);
            count += 1;
        }
        self.record.opponents.push((now_ns, seen));
        io_link::ToBoard::Beacon { count, positions }
    }

    /// The board drove its LEDs at `now_ns`.
    pub fn on_leds(&mut self, bits: u8, now_ns: u64) {
        if self.record.leds.last().map(|&(_, b)| b) != Some(bits) {
            self.record.leds.push((now_ns, bits));
        }
    }
}
