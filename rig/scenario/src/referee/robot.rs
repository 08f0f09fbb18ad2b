//! The robot as the referee sees it: its footprint and its tools (arms that sweep
//! clapperboards, grippers that take cups and stands, arms that lay carpets), each worked by
//! one servo of the plant, at a point of the robot's frame. `[match.robot]` in the scenario;
//! the defaults are the big robot's mechanics (`strategy::game2015`'s servo list: its arms,
//! clamp and gripper, its carpet arms on MF 2).
use serde::Deserialize;

use super::rules::Kind;

/// The robot's mechanics.
#[derive(Debug, Clone, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Mechanics {
    /// Its footprint's radius, mm (contacts with opponents).
    #[serde(default = "default_radius")]
    pub radius_mm: f64,
    /// Its tools.
    #[serde(default = "default_tools", rename = "tool")]
    pub tools: Vec<Tool>,
}

impl Default for Mechanics {
    fn default() -> Self {
        Mechanics {
            radius_mm: default_radius(),
            tools: default_tools(),
        }
    }
}

fn default_radius() -> f64 {
    150.0
}

/// What a tool does.
#[derive(Debug, Clone, Copy, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "kebab-case")]
pub enum ToolKind {
    /// Out, it closes the clapperboards it passes within reach of.
    Arm,
    /// Closing, it takes the elements of `takes` within reach; opening, it leaves them there.
    Gripper,
    /// Out, it lays the carpet it carries (one) where its tip is.
    CarpetArm,
}

/// One tool.
#[derive(Debug, Clone, Copy, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Tool {
    /// What it does.
    pub kind: ToolKind,
    /// The servo that works it (global id).
    pub servo: u8,
    /// It is out (an arm) or closed (a gripper) when the servo's position is above this (PWM:
    /// 0.1 µs of pulse; AX-12: 0..=1023).
    pub active_above: u16,
    /// A gripper opens (leaves what it holds) when the position falls below this.
    #[serde(default)]
    pub release_below: u16,
    /// Where it acts, in the robot's frame (mm: ahead, to the left).
    pub at: [f64; 2],
    /// How close an element must be, mm.
    pub reach_mm: f64,
    /// What a gripper takes.
    pub takes: Option<Kind>,
}

fn default_tools() -> Vec<Tool> {
    let arm = |servo, left: f64| Tool {
        kind: ToolKind::Arm,
        servo,
        active_above: 15_000,
        release_below: 0,
        at: [0.0, left],
        reach_mm: 80.0,
        takes: None,
    };
    let gripper = |servo, above, below, ahead, reach, takes| Tool {
        kind: ToolKind::Gripper,
        servo,
        active_above: above,
        release_below: below,
        at: [ahead, 0.0],
        reach_mm: reach,
        takes: Some(takes),
    };
    let carpet = |servo, left: f64| Tool {
        kind: ToolKind::CarpetArm,
        servo,
        active_above: 15_000,
        release_below: 0,
        at: [150.0, left],
        reach_mm: 0.0,
        takes: None,
    };
    vec![
        arm(10, 200.0),
        arm(11, -200.0),
        gripper(16, 450, 400, 120.0, 60.0, Kind::Cup),
        gripper(18, 500, 400, 110.0, 70.0, Kind::Stand),
        carpet(20, 120.0),
        carpet(21, -120.0),
    ]
}

impl Tool {
    /// Where it acts on the table with the robot at (x, y) heading `theta` (rad).
    pub fn point(&self, x: f64, y: f64, theta: f64) -> (f64, f64) {
        let (s, c) = theta.sin_cos();
        let [a, l] = self.at;
        (x + a * c - l * s, y + a * s + l * c)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_tool_point_turns_with_the_robot() {
        let m = Mechanics::default();
        let left = m.tools[0];
        // Heading +X: the left arm points +Y.
        let (x, y) = left.point(1000.0, 200.0, 0.0);
        assert!((x - 1000.0).abs() < 1e-9 && (y - 400.0).abs() < 1e-9);
        // Heading -X: the left arm points -Y, toward the clapperboards' wall.
        let (x, y) = left.point(1000.0, 200.0, std::f64::consts::PI);
        assert!((x - 1000.0).abs() < 1e-6 && y.abs() < 1e-6);
    }
}
