//! The table's game elements as the robot moves them: a clapperboard closes when an arm, out,
//! passes within reach of it; a cup or a stand is taken when its gripper closes within reach
//! of it, carried with the robot, and left where the gripper opens; a carpet leaves its arm,
//! laid where the arm's tip is, when the arm goes out. Stepped over the chassis's ground
//! truth and the servos' positions as the plant drove them. The elements do not push back on
//! the robot (the chassis model has no table elements): where they end up follows from the
//! robot's motion, not the reverse.
use super::robot::{Mechanics, Tool, ToolKind};
use super::rules::{Area, Kind, Rules, Side};
use strategy::Colour;

/// One element during the match.
#[derive(Debug, Clone, PartialEq)]
pub struct Piece {
    /// Its name.
    pub name: String,
    /// What it is.
    pub kind: Kind,
    /// Whose.
    pub side: Side,
    /// Where it is, mm.
    pub x_mm: f64,
    /// Where it is, mm.
    pub y_mm: f64,
    /// A clapperboard: closed.
    pub closed: bool,
    /// The tool holding it.
    pub held_by: Option<usize>,
    /// When the robot first moved it.
    pub moved_ns: Option<u64>,
}

/// The elements and the tools' states.
#[derive(Debug, Clone)]
pub struct Table {
    /// The elements.
    pub pieces: Vec<Piece>,
    tools: Vec<Tool>,
    active: Vec<bool>,
}

impl Table {
    /// The table at the start: the rules' elements, and one carpet on each carpet arm.
    pub fn new(rules: &Rules, robot: &Mechanics) -> Table {
        let mut pieces: Vec<Piece> = rules
            .elements
            .iter()
            .map(|e| Piece {
                name: e.name.clone(),
                kind: e.kind,
                side: e.side,
                x_mm: e.x_mm,
                y_mm: e.y_mm,
                closed: false,
                held_by: None,
                moved_ns: None,
            })
            .collect();
        for (i, t) in robot.tools.iter().enumerate() {
            if t.kind == ToolKind::CarpetArm {
                pieces.push(Piece {
                    name: format!("carpet-{}", t.servo),
                    kind: Kind::Carpet,
                    side: Side::Any,
                    x_mm: f64::NAN,
                    y_mm: f64::NAN,
                    closed: false,
                    held_by: Some(i),
                    moved_ns: None,
                });
            }
        }
        Table {
            pieces,
            tools: robot.tools.clone(),
            active: vec![false; robot.tools.len()],
        }
    }

    /// The robot at (x, y, theta) at `t_ns`, its servos at `servo(id)` (none: not seen yet).
    pub fn step(&mut self, t_ns: u64, pose: (f64, f64, f64), servo: impl Fn(u8) -> Option<u16>) {
        let (x, y, theta) = pose;
        for (i, tool) in self.tools.iter().enumerate() {
            let (px, py) = tool.point(x, y, theta);
            let pos = servo(tool.servo);
            let was = self.active[i];
            let now = match pos {
                Some(p) if p > tool.active_above => true,
                Some(p) if tool.kind == ToolKind::Gripper => was && p >= tool.release_below,
                _ => false,
            };
            self.active[i] = now;
            let near = |p: &Piece| (p.x_mm - px).hypot(p.y_mm - py) <= tool.reach_mm;
            match tool.kind {
                ToolKind::Arm if now => {
                    for p in self
                        .pieces
                        .iter_mut()
                        .filter(|p| p.kind == Kind::Clapperboard)
                    {
                        if !p.closed && near(p) {
                            p.closed = true;
                            p.moved_ns = Some(t_ns);
                        }
                    }
                }
                ToolKind::Gripper if now && !was => {
                    for p in self.pieces.iter_mut() {
                        if Some(p.kind) == tool.takes && p.held_by.is_none() && near(p) {
                            p.held_by = Some(i);
                            p.moved_ns.get_or_insert(t_ns);
                        }
                    }
                }
                ToolKind::Gripper if !now && was => {
                    for p in self.pieces.iter_mut().filter(|p| p.held_by == Some(i)) {
                        p.held_by = None;
                    }
                }
                ToolKind::CarpetArm if now => {
                    for p in self.pieces.iter_mut().filter(|p| p.held_by == Some(i)) {
                        p.held_by = None;
                        p.x_mm = px;
                        p.y_mm = py;
                        p.moved_ns = Some(t_ns);
                    }
                }
                _ => {}
            }
            // What it holds moves with it.
            for p in self.pieces.iter_mut().filter(|p| p.held_by == Some(i)) {
                p.x_mm = px;
                p.y_mm = py;
            }
        }
    }

    /// Each element's points for `colour` at the end (held elements score nothing: they must
    /// be left).
    pub fn score(&self, rules: &Rules, colour: Colour) -> Vec<u32> {
        let zone: Area = match colour {
            Colour::Yellow => rules.start_zone,
            Colour::Green => rules.start_zone.mirrored(),
        };
        let ours = |s: Side| {
            matches!(
                (s, colour),
                (Side::Any, _) | (Side::Yellow, Colour::Yellow) | (Side::Green, Colour::Green)
            )
        };
        self.pieces
            .iter()
            .map(|p| {
                if p.held_by.is_some() {
                    return 0;
                }
                match p.kind {
                    Kind::Clapperboard if p.closed && ours(p.side) => rules.points.clapperboard,
                    Kind::Cup if zone.contains(p.x_mm, p.y_mm) => rules.points.cup_in_start_zone,
                    Kind::Stand if zone.contains(p.x_mm, p.y_mm) => {
                        rules.points.stand_in_start_zone
                    }
                    Kind::Carpet if rules.stairs.contains(p.x_mm, p.y_mm) => {
                        rules.points.carpet_on_stairs
                    }
                    _ => 0,
                }
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    fn table() -> (Rules, Table) {
        let rules = Rules::default_2015();
        let t = Table::new(&rules, &Mechanics::default());
        (rules, t)
    }

    fn piece<'a>(t: &'a Table, name: &str) -> &'a Piece {
        t.pieces.iter().find(|p| p.name == name).unwrap()
    }

    #[test]
    fn an_arm_out_along_the_wall_closes_the_clapperboards_it_passes() {
        let (rules, mut t) = table();
        let arm_out = |id: u8| (id == 10).then_some(20_000);
        // Driving west along y = 200, heading -X: the left arm sweeps y = 0.
        for x in (200..=1000).rev().step_by(10) {
            t.step(u64::from(x as u32), (f64::from(x), 200.0, PI), arm_out);
        }
        assert!(piece(&t, "clapperboard-320").closed);
        assert!(piece(&t, "clapperboard-920").closed);
        assert!(piece(&t, "clapperboard-620").closed, "green's, passed too");
        assert!(!piece(&t, "clapperboard-2380").closed);
        let points: u32 = t.score(&rules, Colour::Yellow).iter().sum();
        assert_eq!(points, 10, "two of ours; green's scores nothing for yellow");
        // With the arm in (the PWM units wrong by ten: 2000 = 200 µs) nothing closes.
        let (_, mut t) = table();
        for x in (200..=1000).rev().step_by(10) {
            t.step(0, (f64::from(x), 200.0, PI), |id| {
                (id == 10).then_some(2000)
            });
        }
        assert!(!piece(&t, "clapperboard-320").closed);
    }

    #[test]
    fn a_cup_is_taken_when_the_clamp_closes_near_it_and_left_where_it_opens() {
        let (rules, mut t) = table();
        let at = |c: u16| move |id: u8| (id == 16).then_some(c);
        // In front of cup (910, 1170), heading +X, 120 mm ahead: (790, 1170).
        t.step(0, (790.0, 1170.0, 0.0), at(300));
        t.step(1, (790.0, 1170.0, 0.0), at(520));
        assert_eq!(piece(&t, "cup-910-1170").held_by, Some(2));
        // Carried home, then the clamp opens.
        t.step(2, (180.0, 1000.0, PI), at(520));
        t.step(3, (180.0, 1000.0, PI), at(300));
        let cup = piece(&t, "cup-910-1170");
        assert_eq!(cup.held_by, None);
        assert!((cup.x_mm - 60.0).abs() < 1e-6 && (cup.y_mm - 1000.0).abs() < 1e-6);
        let points: u32 = t.score(&rules, Colour::Yellow).iter().sum();
        assert_eq!(points, 4);
        assert_eq!(t.score(&rules, Colour::Green).iter().sum::<u32>(), 0);
    }

    #[test]
    fn a_clamp_closing_far_from_any_cup_takes_nothing() {
        let (_, mut t) = table();
        t.step(0, (1500.0, 1000.0, 0.0), |id| (id == 16).then_some(300));
        t.step(1, (1500.0, 1000.0, 0.0), |id| (id == 16).then_some(520));
        assert!(t
            .pieces
            .iter()
            .all(|p| p.held_by.is_none() || p.kind == Kind::Carpet));
    }
}
