//! The `[match]` table of a scenario: the IA board's panel as the team sets it (colour,
//! strategy potentiometer, small/big jumper), when the start jack is pulled and the buttons
//! pressed, and the opponents on the table as scripted tracks, as the match plant plays them
//! (`crate::match_plant`) over the IA board's I/O link.
//!
//! ```toml
//! [match]
//! colour = "yellow"         # or "green"
//! strategy_pot = 0          # 12-bit counts: 0..=1364 strategy 0, ..=2729 1, ..=4095 2
//! big_robot = true
//! jack_pulled_ms = 1000     # from the boot
//! presses = [{ at_ms = 500, button = "push" }]
//!
//! [[match.opponent]]
//! name = "opponent"
//! track = [{ at_ms = 0, x_mm = 2800, y_mm = 1000 }, { at_ms = 6000, x_mm = 2200, y_mm = 600 }]
//! ```
use serde::Deserialize;

/// The `[match]` table.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MatchSpec {
    /// The colour switch.
    #[serde(default)]
    pub colour: ColourSpec,
    /// The strategy potentiometer (12-bit ADC counts).
    #[serde(default)]
    pub strategy_pot: u16,
    /// The small/big jumper on "big robot".
    #[serde(default = "default_true")]
    pub big_robot: bool,
    /// The start jack is in its socket at boot.
    #[serde(default = "default_true")]
    pub jack_at_boot: bool,
    /// When the jack is pulled (ms after the boot); none: never.
    pub jack_pulled_ms: Option<u64>,
    /// Button presses, in time order.
    #[serde(default)]
    pub presses: Vec<Press>,
    /// The opponents.
    #[serde(default, rename = "opponent")]
    pub opponents: Vec<OpponentSpec>,
    /// Our robot's footprint and tools, as the referee sees them.
    #[serde(default)]
    pub robot: crate::referee::robot::Mechanics,
}

fn default_true() -> bool {
    true
}

/// A team colour.
#[derive(Debug, Clone, Copy, Deserialize, PartialEq, Eq, Default)]
#[serde(rename_all = "kebab-case")]
pub enum ColourSpec {
    /// The side the tables are written for (x < 1500).
    #[default]
    Yellow,
    /// Mirrored.
    Green,
}

/// One button press.
#[derive(Debug, Clone, Copy, Deserialize, PartialEq, Eq)]
#[serde(deny_unknown_fields)]
pub struct Press {
    /// When it is pressed, ms after the boot.
    pub at_ms: u64,
    /// Which button.
    pub button: Button,
    /// How long it is held, ms.
    #[serde(default = "default_hold")]
    pub hold_ms: u64,
}

fn default_hold() -> u64 {
    100
}

/// The IA board's buttons.
#[derive(Debug, Clone, Copy, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "kebab-case")]
pub enum Button {
    /// Re-latch the inputs.
    Push,
    /// Send the start pose again.
    Button1,
    /// The LED test.
    Button2,
}

impl Button {
    /// Its bit in `io_link::Panel::buttons`.
    pub fn bit(self) -> u8 {
        match self {
            Button::Push => 1,
            Button::Button1 => 2,
            Button::Button2 => 4,
        }
    }
}

/// An opponent robot: a scripted track (a parked robot has one point), on the table from
/// `from_ms` until `until_ms` (the homologation's wooden robot, put in the way then removed).
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OpponentSpec {
    /// Its name in the report.
    pub name: String,
    /// Its radius, mm.
    #[serde(default = "default_radius")]
    pub radius_mm: u32,
    /// Where it is: between two points it moves in a straight line at constant speed; before
    /// the first it waits at the first, after the last it stays at the last.
    pub track: Vec<TrackPoint>,
    /// It appears on the table then (ms after the boot).
    #[serde(default)]
    pub from_ms: u64,
    /// It is taken off the table then.
    pub until_ms: Option<u64>,
}

fn default_radius() -> u32 {
    150
}

/// A point of an opponent's track.
#[derive(Debug, Clone, Copy, Deserialize, PartialEq, Eq)]
#[serde(deny_unknown_fields)]
pub struct TrackPoint {
    /// When it is there, ms after the boot.
    pub at_ms: u64,
    /// X, mm.
    pub x_mm: i32,
    /// Y, mm.
    pub y_mm: i32,
}

impl OpponentSpec {
    /// Where it is at `t_ms` (mm), if on the table.
    pub fn at(&self, t_ms: f64) -> Option<(f64, f64)> {
        if t_ms < self.from_ms as f64 || self.until_ms.is_some_and(|u| t_ms >= u as f64) {
            return None;
        }
        let first = self.track.first()?;
        let mut prev = first;
        for p in &self.track {
            if t_ms < p.at_ms as f64 {
                if p.at_ms == prev.at_ms {
                    return Some((f64::from(p.x_mm), f64::from(p.y_mm)));
                }
                let k = (t_ms - prev.at_ms as f64) / (p.at_ms - prev.at_ms) as f64;
                let k = k.clamp(0.0, 1.0);
                let lerp = |a: i32, b: i32| f64::from(a) + k * f64::from(b - a);
                return Some((lerp(prev.x_mm, p.x_mm), lerp(prev.y_mm, p.y_mm)));
            }
            prev = p;
        }
        Some((f64::from(prev.x_mm), f64::from(prev.y_mm)))
    }
}

impl MatchSpec {
    /// What makes no sense, with the field to point at; `has_ia` says whether the scenario has
    /// an IA board (QEMU `firmware = "ia"` or native `board = "ia"`).
    pub fn problem(&self, has_ia: bool) -> Option<(&'static str, String)> {
        if !has_ia {
            return Some((
                "match",
                "match: the panel is the IA board's, and this scenario has none (add a node with firmware = \"ia\" or board = \"ia\", address = 0)".into(),
            ));
        }
        if self.strategy_pot > 4095 {
            return Some((
                "strategy_pot",
                format!(
                    "match: strategy_pot = {}: the potentiometer reads 12-bit counts, 0..=4095",
                    self.strategy_pot
                ),
            ));
        }
        if !self.jack_at_boot && self.jack_pulled_ms.is_some() {
            return Some((
                "jack_pulled_ms",
                "match: jack_pulled_ms with jack_at_boot = false: a jack that is not in cannot be pulled".into(),
            ));
        }
        if let Some(w) = self.presses.windows(2).find(|w| w[1].at_ms < w[0].at_ms) {
            return Some((
                "presses",
                format!(
                    "match: a press at {} ms comes after one at {} ms: list them in time order",
                    w[1].at_ms, w[0].at_ms
                ),
            ));
        }
        if self.opponents.len() > io_link::MAX_BEACONS {
            return Some((
                "opponent",
                format!(
                    "match: {} opponents, more than the beacon's {}",
                    self.opponents.len(),
                    io_link::MAX_BEACONS
                ),
            ));
        }
        for o in &self.opponents {
            if o.track.is_empty() {
                return Some((
                    "opponent",
                    format!("match: opponent {}: its track has no point", o.name),
                ));
            }
            if let Some(w) = o.track.windows(2).find(|w| w[1].at_ms < w[0].at_ms) {
                return Some((
                    "opponent",
                    format!(
                        "match: opponent {}: its point at {} ms comes after one at {} ms: list them in time order",
                        o.name, w[1].at_ms, w[0].at_ms
                    ),
                ));
            }
            if let Some(p) = o
                .track
                .iter()
                .find(|p| !(0..=3000).contains(&p.x_mm) || !(0..=2000).contains(&p.y_mm))
            {
                return Some((
                    "opponent",
                    format!(
                        "match: opponent {}: ({}, {}) mm is off the 3000 x 2000 mm table",
                        o.name, p.x_mm, p.y_mm
                    ),
                ));
            }
        }
        None
    }

    /// The panel at `t_ms` after the boot.
    pub fn panel_at(&self, t_ms: u64) -> io_link::Panel {
        let jack = self.jack_at_boot && self.jack_pulled_ms.is_none_or(|p| t_ms < p);
        let buttons = self
            .presses
            .iter()
            .filter(|p| (p.at_ms..p.at_ms + p.hold_ms).contains(&t_ms))
            .fold(0, |b, p| b | p.button.bit());
        io_link::Panel {
            jack_inserted: jack,
            colour_green: self.colour == ColourSpec::Green,
            strategy_pot: self.strategy_pot,
            big_robot: self.big_robot,
            buttons,
        }
    }

    /// The times (ms after the boot) at which the panel changes, in order.
    pub fn panel_changes(&self) -> Vec<u64> {
        let mut t: Vec<u64> = self
            .presses
            .iter()
            .flat_map(|p| [p.at_ms, p.at_ms + p.hold_ms])
            .chain(self.jack_pulled_ms)
            .collect();
        t.sort_unstable();
        t.dedup();
        t
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn spec(text: &str) -> MatchSpec {
        toml::from_str(text).unwrap()
    }

    #[test]
    fn the_panel_follows_the_jack_and_the_presses() {
        let m = spec("jack_pulled_ms = 1000\npresses = [{ at_ms = 200, button = \"push\" }]");
        assert!(m.panel_at(0).jack_inserted);
        assert_eq!(m.panel_at(250).buttons, 1);
        assert_eq!(m.panel_at(300).buttons, 0);
        assert!(!m.panel_at(1000).jack_inserted);
        assert_eq!(m.panel_changes(), [200, 300, 1000]);
        assert_eq!(m.problem(true), None);
        assert_eq!(m.problem(false).map(|p| p.0), Some("match"));
    }

    #[test]
    fn an_opponent_moves_along_its_track_and_leaves_when_taken_off() {
        let m = spec(
            "[[opponent]]\nname = \"o\"\nfrom_ms = 100\nuntil_ms = 5000\ntrack = [{ at_ms = 1000, x_mm = 1000, y_mm = 1000 }, { at_ms = 2000, x_mm = 2000, y_mm = 1000 }]",
        );
        let o = &m.opponents[0];
        assert_eq!(o.at(50.0), None);
        assert_eq!(o.at(500.0), Some((1000.0, 1000.0)));
        assert_eq!(o.at(1500.0), Some((1500.0, 1000.0)));
        assert_eq!(o.at(3000.0), Some((2000.0, 1000.0)));
        assert_eq!(o.at(5000.0), None);
    }

    #[test]
    fn nonsense_is_refused_naming_the_field() {
        assert_eq!(
            spec("strategy_pot = 5000").problem(true).map(|p| p.0),
            Some("strategy_pot")
        );
        assert_eq!(
            spec("jack_at_boot = false\njack_pulled_ms = 5")
                .problem(true)
                .map(|p| p.0),
            Some("jack_pulled_ms")
        );
        let off =
            spec("[[opponent]]\nname = \"o\"\ntrack = [{ at_ms = 0, x_mm = 3500, y_mm = 0 }]");
        assert!(off.problem(true).unwrap().1.contains("off the"));
    }
}
