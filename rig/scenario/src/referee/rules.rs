//! The referee's rules file (`specs/rules/2015.toml`): the start zone, the stairs, the game
//! elements and their points, written from the rules and never read from the IA's strategy
//! table.
use serde::Deserialize;

/// The rules the rig ships with (`specs/rules/2015.toml`).
pub const RULES_2015: &str = include_str!("../../../../specs/rules/2015.toml");

/// A rules file.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Rules {
    /// Its name (kept in the report).
    pub name: String,
    /// The match's length, s.
    pub match_s: u64,
    /// Yellow's start zone (green's is its mirror).
    pub start_zone: Area,
    /// Where carpets score.
    pub stairs: Area,
    /// Points.
    pub points: Points,
    /// The elements on the table at the start.
    #[serde(rename = "element")]
    pub elements: Vec<ElementSpec>,
}

/// A rectangle of the table, mm.
#[derive(Debug, Clone, Copy, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Area {
    /// From, to.
    pub x_mm: [f64; 2],
    /// From, to.
    pub y_mm: [f64; 2],
}

impl Area {
    /// Whether (x, y) is inside.
    pub fn contains(&self, x: f64, y: f64) -> bool {
        (self.x_mm[0]..=self.x_mm[1]).contains(&x) && (self.y_mm[0]..=self.y_mm[1]).contains(&y)
    }

    /// Its mirror for the green side (x -> 3000 - x).
    pub fn mirrored(&self) -> Area {
        Area {
            x_mm: [3000.0 - self.x_mm[1], 3000.0 - self.x_mm[0]],
            y_mm: self.y_mm,
        }
    }
}

/// Points per scoring element.
#[derive(Debug, Clone, Copy, Deserialize, PartialEq, Eq)]
#[serde(deny_unknown_fields)]
pub struct Points {
    /// One of the team's clapperboards closed.
    pub clapperboard: u32,
    /// A cup in the team's start zone.
    pub cup_in_start_zone: u32,
    /// A stand in the team's start zone.
    pub stand_in_start_zone: u32,
    /// A carpet laid on the stairs.
    pub carpet_on_stairs: u32,
}

/// Kinds of element.
#[derive(Debug, Clone, Copy, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "kebab-case")]
pub enum Kind {
    /// Closed by an arm sweeping it.
    Clapperboard,
    /// Taken by the cup clamp.
    Cup,
    /// Taken by the stand gripper.
    Stand,
    /// Carried by the robot from the start, laid by a carpet arm.
    Carpet,
}

impl Kind {
    /// Its name in the report.
    pub fn name(self) -> &'static str {
        match self {
            Kind::Clapperboard => "clapperboard",
            Kind::Cup => "cup",
            Kind::Stand => "stand",
            Kind::Carpet => "carpet",
        }
    }
}

/// Whose element.
#[derive(Debug, Clone, Copy, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "kebab-case")]
pub enum Side {
    /// Yellow's.
    Yellow,
    /// Green's.
    Green,
    /// Either team's.
    Any,
}

/// One element of the table at the start.
#[derive(Debug, Clone, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct ElementSpec {
    /// Its name.
    pub name: String,
    /// What it is.
    pub kind: Kind,
    /// Whose.
    pub side: Side,
    /// Where, mm.
    pub x_mm: f64,
    /// Where, mm.
    pub y_mm: f64,
}

impl Rules {
    /// The rules the rig ships with.
    pub fn default_2015() -> Rules {
        toml::from_str(RULES_2015).expect("specs/rules/2015.toml is valid (tested)")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_shipped_rules_read_and_mirror() {
        let r = Rules::default_2015();
        assert_eq!(r.match_s, 90);
        assert!(r.start_zone.contains(200.0, 1000.0));
        assert!(r.start_zone.mirrored().contains(2800.0, 1000.0));
        assert!(!r.start_zone.mirrored().contains(200.0, 1000.0));
        let kinds = |k| r.elements.iter().filter(|e| e.kind == k).count();
        assert_eq!(kinds(Kind::Clapperboard), 6);
        assert_eq!(kinds(Kind::Stand), 16);
        assert_eq!(kinds(Kind::Carpet), 0, "carpets start on the robots");
    }
}
