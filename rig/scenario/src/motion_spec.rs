//! The motion part of a scenario spec: the `[chassis]` an MF board drives (the
//! `emulators::chassis` model on that board's I/O link) and the motion orders the emulated IA
//! sends (`goto`, `rotate_to`, `move_straight`, `stop`, `set_speed_limits` stimuli), with their
//! checks. See `specs/goto-square.toml`.
use serde::Deserialize;

use bus_protocol::{Goto, Message, MoveStraight, RotateTo, SetPose, SetSpeedLimits, Stop};

/// The robot's chassis, driven by one QEMU MF board over its I/O link.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ChassisSpec {
    /// Bus address of the MF board that drives it (a QEMU node of the topology).
    pub board: u8,
    /// Start x (mm, table frame). The rig sets the board's odometry to the start pose with a
    /// `SetPose` before the first stimulus.
    pub x_mm: i16,
    /// Start y (mm).
    pub y_mm: i16,
    /// Start heading (mrad, counter-clockwise from +x, `-3142..=3142`).
    #[serde(default)]
    pub theta_mrad: i16,
    /// Encoder counts per encoder-wheel revolution (quadrature edges). The MF firmware's
    /// odometry assumes 14 400 (issue 9's encoder wheels): another value makes the odometry
    /// wrong on purpose.
    #[serde(default = "default_cpr")]
    pub counts_per_rev: u32,
    /// Encoder wheel slip: each model sub-step loses a random fraction in `[0, slip)` of its
    /// travel (0 = off).
    #[serde(default)]
    pub slip: f64,
    /// Encoder noise: ± this many counts on every reading (0 = off).
    #[serde(default)]
    pub noise_counts: u32,
    /// Seed of the slip and noise draws.
    #[serde(default)]
    pub seed: u64,
    /// From this time on (ms after the scenario starts) the right encoder reads a constant
    /// count, as a broken or unplugged encoder would.
    pub stuck_encoder_at_ms: Option<u64>,
    /// `[chassis.limits]`: the robot's motion as the team requires it, what the motion judge
    /// computes each leg's theoretical time from (with the `SetSpeedLimits` the IA sends) and
    /// the turn-in-place threshold it checks. Without it, [`RobotLimits::REQUIRED`].
    pub limits: Option<RobotLimits>,
}

fn default_cpr() -> u32 {
    14_400
}

/// `[chassis.limits]`: the speed and acceleration limits the robot must drive at, and the
/// angular error above which it must turn in place (the team's requirement, issue 9), written
/// in the spec so the judge's theoretical times never come from the firmware's own constants:
/// a units bug in the firmware cannot move the oracle with it. Every key is required.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RobotLimits {
    /// Cruise (maximum) forward speed (mm/s).
    pub speed_mm_s: f64,
    /// Forward acceleration and deceleration (mm/s²).
    pub accel_mm_s2: f64,
    /// Rotation speed (mrad/s).
    pub rot_speed_mrad_s: f64,
    /// Angular acceleration and deceleration (mrad/s²).
    pub rot_accel_mrad_s2: f64,
    /// Angular error (mrad) above which a `goto` turns in place before advancing.
    pub turn_in_place_mrad: f64,
}

impl RobotLimits {
    /// The rig's default, for a `[chassis]` without `limits`: issue 9's robot, 0.5 m/s at
    /// 1 m/s², 3 rad/s at 10 rad/s², turning in place above 0.35 rad. Written here, in the rig,
    /// from the requirement; never read from the firmware (`motion::Config`).
    pub const REQUIRED: RobotLimits = RobotLimits {
        speed_mm_s: 500.0,
        accel_mm_s2: 1000.0,
        rot_speed_mrad_s: 3000.0,
        rot_accel_mrad_s2: 10_000.0,
        turn_in_place_mrad: 350.0,
    };

    /// What makes no sense: the message names the key as `limits.<key> = <value>`.
    pub fn problem(&self) -> Option<String> {
        let keys = [
            ("speed_mm_s", self.speed_mm_s),
            ("accel_mm_s2", self.accel_mm_s2),
            ("rot_speed_mrad_s", self.rot_speed_mrad_s),
            ("rot_accel_mrad_s2", self.rot_accel_mrad_s2),
            ("turn_in_place_mrad", self.turn_in_place_mrad),
        ];
        if let Some((key, v)) = keys.iter().find(|(_, v)| !(v.is_finite() && *v > 0.0)) {
            return Some(format!(
                "limits.{key} = {v}: a limit is a finite number > 0"
            ));
        }
        if self.turn_in_place_mrad > 3142.0 {
            return Some(format!(
                "limits.turn_in_place_mrad = {}: an angular error is at most 3142 mrad (half a turn)",
                self.turn_in_place_mrad
            ));
        }
        None
    }
}

/// `goto = { board = 1, x_mm = 2000, y_mm = 700 }`.
#[derive(Debug, Clone, Copy, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GotoSpec {
    /// The MF board.
    pub board: u8,
    /// Target x (mm).
    pub x_mm: i16,
    /// Target y (mm).
    pub y_mm: i16,
}

/// `rotate_to = { board = 1, theta_mrad = 1571 }`.
#[derive(Debug, Clone, Copy, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RotateSpec {
    /// The MF board.
    pub board: u8,
    /// Target heading (mrad).
    pub theta_mrad: i16,
}

/// `move_straight = { board = 1, distance_mm = -300 }`.
#[derive(Debug, Clone, Copy, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StraightSpec {
    /// The MF board.
    pub board: u8,
    /// Signed distance (mm).
    pub distance_mm: i16,
}

/// `stop = { board = 1 }`.
#[derive(Debug, Clone, Copy, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StopSpec {
    /// The MF board.
    pub board: u8,
}

/// `set_speed_limits = { board = 1, linear_mm_s = 300, angular_mrad_s = 2000 }`.
#[derive(Debug, Clone, Copy, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SpeedLimitsSpec {
    /// The MF board.
    pub board: u8,
    /// Cruise speed (mm/s, > 0).
    pub linear_mm_s: u16,
    /// Rotation speed (mrad/s, > 0).
    pub angular_mrad_s: u16,
}

/// One motion order of a stimulus, as the IA sends it (unicast, answered `Ack`/`Nack`).
#[derive(Debug, Clone, Copy)]
pub enum MotionOrder {
    /// `Goto`.
    Goto(GotoSpec),
    /// `RotateTo`.
    Rotate(RotateSpec),
    /// `MoveStraight`.
    Straight(StraightSpec),
    /// `Stop`.
    Stop(StopSpec),
    /// `SetSpeedLimits`.
    SpeedLimits(SpeedLimitsSpec),
}

impl MotionOrder {
    /// The board it is addressed to.
    pub fn board(&self) -> u8 {
        match self {
            MotionOrder::Goto(s) => s.board,
            MotionOrder::Rotate(s) => s.board,
            MotionOrder::Straight(s) => s.board,
            MotionOrder::Stop(s) => s.board,
            MotionOrder::SpeedLimits(s) => s.board,
        }
    }

    /// The message on the wire.
    pub fn message(&self) -> Message {
        match *self {
            MotionOrder::Goto(g) => Goto {
                x_mm: g.x_mm,
                y_mm: g.y_mm,
            }
            .into(),
            MotionOrder::Rotate(r) => RotateTo {
                theta_mrad: r.theta_mrad,
            }
            .into(),
            MotionOrder::Straight(s) => MoveStraight {
                distance_mm: s.distance_mm,
            }
            .into(),
            MotionOrder::Stop(_) => Stop {}.into(),
            MotionOrder::SpeedLimits(l) => SetSpeedLimits {
                linear_mm_s: l.linear_mm_s,
                angular_mrad_s: l.angular_mrad_s,
            }
            .into(),
        }
    }

    /// `true` for the orders that move the robot to a target (a leg the report judges).
    pub fn is_leg(&self) -> bool {
        matches!(
            self,
            MotionOrder::Goto(_) | MotionOrder::Rotate(_) | MotionOrder::Straight(_)
        )
    }
}

impl ChassisSpec {
    /// The `SetPose` that starts the board's odometry at the chassis's start pose.
    pub fn set_pose(&self) -> SetPose {
        SetPose {
            x_mm: self.x_mm,
            y_mm: self.y_mm,
            theta_mrad: self.theta_mrad,
        }
    }

    /// The limits the motion judge holds the robot to: `[chassis.limits]`, else
    /// [`RobotLimits::REQUIRED`].
    pub fn limits(&self) -> RobotLimits {
        self.limits.unwrap_or(RobotLimits::REQUIRED)
    }

    /// The model's configuration.
    pub fn model_config(&self) -> emulators::chassis::ChassisConfig {
        emulators::chassis::ChassisConfig {
            encoder_counts_per_rev: self.counts_per_rev,
            encoder_slip: self.slip,
            encoder_noise_counts: self.noise_counts,
            seed: self.seed,
            ..Default::default()
        }
    }

    /// What makes no sense: `(field, message)`, the field named as in the spec.
    pub fn problem(&self, boards: &[u8]) -> Option<(&'static str, String)> {
        let cfg = self.model_config();
        let r = cfg.robot_radius_mm;
        if !boards.contains(&self.board) {
            return Some((
                "board",
                format!(
                    "chassis: board = {}, but no QEMU board of the topology has that address ({boards:?})",
                    self.board
                ),
            ));
        }
        let (x, y) = (f64::from(self.x_mm), f64::from(self.y_mm));
        if !(r..=cfg.table_x_mm - r).contains(&x) {
            return Some((
                "x_mm",
                format!(
                    "chassis: x_mm = {x}: the robot ({r} mm footprint radius) must start on the table, {r} to {}",
                    cfg.table_x_mm - r
                ),
            ));
        }
        if !(r..=cfg.table_y_mm - r).contains(&y) {
            return Some((
                "y_mm",
                format!(
                    "chassis: y_mm = {y}: the robot ({r} mm footprint radius) must start on the table, {r} to {}",
                    cfg.table_y_mm - r
                ),
            ));
        }
        if !(-3142..=3142).contains(&self.theta_mrad) {
            return Some((
                "theta_mrad",
                format!(
                    "chassis: theta_mrad = {}: a heading is -3142 to 3142 mrad",
                    self.theta_mrad
                ),
            ));
        }
        if self.counts_per_rev == 0 {
            return Some((
                "counts_per_rev",
                "chassis: counts_per_rev = 0: an encoder has at least one count per turn".into(),
            ));
        }
        if let Some(p) = self.limits.as_ref().and_then(RobotLimits::problem) {
            // Reported at the `[chassis]` table (the spans know its keys, not the sub-table's).
            return Some(("limits", format!("chassis: {p}")));
        }
        if !(0.0..1.0).contains(&self.slip) {
            return Some((
                "slip",
                format!(
                    "chassis: slip = {}: a fraction of the travel lost, 0 (off) to below 1",
                    self.slip
                ),
            ));
        }
        None
    }
}

/// What makes no sense in a motion order: `(field, message)`.
pub fn order_problem(
    order: &MotionOrder,
    chassis: Option<&ChassisSpec>,
) -> Option<(&'static str, String)> {
    if chassis.is_none_or(|c| c.board != order.board()) {
        return Some((
            "board",
            format!(
                "board = {}: motion orders go to the board that drives the [chassis] ({})",
                order.board(),
                chassis.map_or("there is none".to_string(), |c| format!(
                    "board {}",
                    c.board
                ))
            ),
        ));
    }
    match order {
        MotionOrder::Rotate(r) if !(-3142..=3142).contains(&r.theta_mrad) => Some((
            "theta_mrad",
            format!(
                "theta_mrad = {}: a heading is -3142 to 3142 mrad",
                r.theta_mrad
            ),
        )),
        MotionOrder::SpeedLimits(l) if l.linear_mm_s == 0 => Some((
            "linear_mm_s",
            "linear_mm_s = 0: the cruise speed must be > 0".into(),
        )),
        MotionOrder::SpeedLimits(l) if l.angular_mrad_s == 0 => Some((
            "angular_mrad_s",
            "angular_mrad_s = 0: the rotation speed must be > 0".into(),
        )),
        _ => None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::spec::Scenario;
    use std::path::Path;

    const HEAD: &str = concat!(
        "name = \"x\"\nduration_ms = 5\n",
        "[[node]]\nkind = \"emulated-ia\"\nname = \"ia\"\npoll = [1]\n",
        "[[node]]\nkind = \"qemu\"\nname = \"mf1\"\nfirmware = \"mf\"\naddress = 1\n",
        "[chassis]\nboard = 1\nx_mm = 1000\ny_mm = 700\n",
    );
    const LIMITS: &str = "[chassis.limits]\nspeed_mm_s = 400\naccel_mm_s2 = 800.5\nrot_speed_mrad_s = 2000\nrot_accel_mrad_s2 = 5000\nturn_in_place_mrad = 300\n";

    fn parse(text: &str) -> Result<Scenario, String> {
        Scenario::parse(text, Path::new("specs/bad.toml")).map_err(|e| e.to_string())
    }

    #[test]
    fn the_limits_are_the_specs() {
        let s = parse(&format!("{HEAD}{LIMITS}")).unwrap();
        assert_eq!(
            s.chassis.unwrap().limits(),
            RobotLimits {
                speed_mm_s: 400.0,
                accel_mm_s2: 800.5,
                rot_speed_mrad_s: 2000.0,
                rot_accel_mrad_s2: 5000.0,
                turn_in_place_mrad: 300.0,
            }
        );
    }

    #[test]
    fn without_limits_the_rigs_documented_requirement_applies() {
        let s = parse(HEAD).unwrap();
        assert_eq!(s.chassis.unwrap().limits(), RobotLimits::REQUIRED);
        assert_eq!(RobotLimits::REQUIRED.speed_mm_s, 500.0);
    }

    #[test]
    fn every_goto_spec_states_its_limits() {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../specs");
        let mut seen = 0;
        for entry in std::fs::read_dir(&dir).unwrap() {
            let path = entry.unwrap().path();
            let name = path.file_name().unwrap().to_string_lossy().to_string();
            if !(name.starts_with("goto-") && name.ends_with(".toml")) {
                continue;
            }
            let s = Scenario::load(&path).unwrap_or_else(|e| panic!("{e}"));
            let c = s.chassis.unwrap_or_else(|| panic!("{name}: no [chassis]"));
            assert!(c.limits.is_some(), "{name}: no [chassis.limits]");
            seen += 1;
        }
        assert!(seen >= 5, "{seen} goto specs");
    }

    #[test]
    fn a_missing_or_unknown_limit_is_refused_with_its_line() {
        let e = parse(&format!(
            "{HEAD}{}",
            LIMITS.replace("turn_in_place_mrad = 300\n", "")
        ))
        .unwrap_err();
        assert!(
            e.starts_with("specs/bad.toml:") && e.contains("turn_in_place_mrad"),
            "{e}"
        );
        let text = format!("{HEAD}{LIMITS}speed_m_s = 1\n");
        let e = parse(&text).unwrap_err();
        let line = text
            .lines()
            .position(|l| l.starts_with("speed_m_s"))
            .unwrap()
            + 1;
        assert!(
            e.starts_with(&format!("specs/bad.toml:{line}:")) && e.contains("speed_m_s"),
            "{e}"
        );
    }

    #[test]
    fn nonsense_limits_are_refused_naming_file_line_and_key() {
        let chassis_line = HEAD.lines().position(|l| l == "[chassis]").unwrap() + 1;
        for (from, to, expected) in [
            (
                "speed_mm_s = 400",
                "speed_mm_s = 0",
                "limits.speed_mm_s = 0",
            ),
            (
                "accel_mm_s2 = 800.5",
                "accel_mm_s2 = -1",
                "limits.accel_mm_s2 = -1",
            ),
            (
                "rot_speed_mrad_s = 2000",
                "rot_speed_mrad_s = nan",
                "limits.rot_speed_mrad_s = NaN",
            ),
            (
                "turn_in_place_mrad = 300",
                "turn_in_place_mrad = 4000",
                "limits.turn_in_place_mrad = 4000",
            ),
        ] {
            let e = parse(&format!("{HEAD}{}", LIMITS.replace(from, to))).unwrap_err();
            assert!(
                e.starts_with(&format!("specs/bad.toml:{chassis_line}:"))
                    && e.contains(&format!(": chassis: {expected}")),
                "{to}: {e}"
            );
        }
    }
}
