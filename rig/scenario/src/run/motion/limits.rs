//! The limits a leg is judged at, and its theoretical time, computed in the rig: the spec's
//! `[chassis.limits]` (the team's requirement), then each `SetSpeedLimits` / `SetAccelLimits`
//! the IA sent the board and the board acknowledged, read as `specs/protocol.md` defines them.
//! Nothing here comes from the firmware's crates (`motion::Config`, `board_logic::mf`): a units
//! bug there cannot move the oracle with it.
use bus_protocol::Message;

use super::frames::Order;
use crate::motion_spec::RobotLimits;

/// Speed and acceleration limits (mm, rad, s).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Limits {
    /// Cruise speed (mm/s).
    pub speed_mm_s: f64,
    /// Forward acceleration and deceleration (mm/s²).
    pub accel_mm_s2: f64,
    /// Rotation speed (rad/s).
    pub rot_speed_rad_s: f64,
    /// Angular acceleration and deceleration (rad/s²).
    pub rot_accel_rad_s2: f64,
}

impl Limits {
    /// The spec's requirement.
    pub fn required(r: &RobotLimits) -> Limits {
        Limits {
            speed_mm_s: r.speed_mm_s,
            accel_mm_s2: r.accel_mm_s2,
            rot_speed_rad_s: r.rot_speed_mrad_s / 1000.0,
            rot_accel_rad_s2: r.rot_accel_mrad_s2 / 1000.0,
        }
    }

    /// The limits once the board has taken `order` (protocol.md: `SetSpeedLimits` sets the
    /// maximum forward speed in mm/s and rotation speed in mrad/s; `SetAccelLimits` the
    /// accelerations in mm/s² and mrad/s²); any other message changes nothing.
    pub fn after(self, order: &Message) -> Limits {
        match order {
            Message::SetSpeedLimits(l) => Limits {
                speed_mm_s: f64::from(l.linear_mm_s),
                rot_speed_rad_s: f64::from(l.angular_mrad_s) / 1000.0,
                ..self
            },
            Message::SetAccelLimits(l) => Limits {
                accel_mm_s2: f64::from(l.linear_mm_s2),
                rot_accel_rad_s2: f64::from(l.angular_mrad_s2) / 1000.0,
                ..self
            },
            _ => self,
        }
    }

    /// Theoretical time (s) of a leg: a rotation by `turn_rad`, then a straight run of
    /// `distance_mm`, each from rest to rest at these limits.
    pub fn leg_s(&self, turn_rad: f64, distance_mm: f64) -> f64 {
        profile_s(turn_rad, self.rot_speed_rad_s, self.rot_accel_rad_s2)
            + profile_s(distance_mm, self.speed_mm_s, self.accel_mm_s2)
    }
}

/// Time (s) to cover `distance` (either sign) from rest to rest with speed at most `v_max` and
/// acceleration `accel`: a trapezoid (accelerate to `v_max`, cruise, decelerate) when the
/// distance allows the cruise speed (`|d| ≥ v²/a`), `|d|/v + v/a`; else a triangle (accelerate
/// half way, decelerate), `2·√(|d|/a)`.
pub fn profile_s(distance: f64, v_max: f64, accel: f64) -> f64 {
    let d = distance.abs();
    if d == 0.0 {
        0.0
    } else if d * accel >= v_max * v_max {
        d / v_max + v_max / accel
    } else {
        2.0 * (d / accel).sqrt()
    }
}

/// The limits over a run: the required ones, then one change per acknowledged order.
#[derive(Debug, Clone)]
pub struct Schedule {
    initial: Limits,
    /// (order's wire end µs, limits from then on), in wire order.
    changes: Vec<(f64, Limits)>,
}

impl Schedule {
    /// From `required`, following each of `orders` (the IA's to the board) that the board
    /// acknowledged.
    pub fn new(required: Limits, orders: &[Order]) -> Schedule {
        let mut now = required;
        let mut changes = Vec::new();
        for o in orders.iter().filter(|o| o.acknowledged()) {
            let next = now.after(&o.message);
            if next != now {
                changes.push((o.t_us, next));
                now = next;
            }
        }
        Schedule {
            initial: required,
            changes,
        }
    }

    /// The limits in force for an order sent at `t_us`: those of the last acknowledged
    /// change whose order was on the wire before it.
    pub fn at(&self, t_us: f64) -> Limits {
        self.changes
            .iter()
            .rev()
            .find(|(t, _)| *t < t_us)
            .map_or(self.initial, |(_, l)| *l)
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use bus_protocol::{Ack, Goto, Instruction, Nack, NackCode, SetAccelLimits, SetSpeedLimits};

    /// Issue 9's robot, as the judges' tests use it.
    pub(crate) const REQ: Limits = Limits {
        speed_mm_s: 500.0,
        accel_mm_s2: 1000.0,
        rot_speed_rad_s: 3.0,
        rot_accel_rad_s2: 10.0,
    };

    fn close(a: f64, b: f64) -> bool {
        (a - b).abs() < 1e-9
    }

    #[test]
    fn a_long_run_is_a_trapezoid_and_a_short_one_a_triangle() {
        // 1 m at 0.5 m/s, 1 m/s²: 0.5 s up, 1.5 s cruise (750 mm), 0.5 s down.
        assert!(close(profile_s(1000.0, 500.0, 1000.0), 2.5));
        assert!(close(profile_s(-1000.0, 500.0, 1000.0), 2.5), "either sign");
        // Just the cruise speed: 250 mm, 0.5 s up and 0.5 s down, both formulas agree.
        assert!(close(profile_s(250.0, 500.0, 1000.0), 1.0));
        // 100 mm never reaches 500 mm/s: 2·√(0.1) s.
        assert!(close(profile_s(100.0, 500.0, 1000.0), 2.0 * 0.1f64.sqrt()));
        assert_eq!(profile_s(0.0, 500.0, 1000.0), 0.0);
        // A faster robot is faster: the oracle sees a changed limit.
        assert!(profile_s(1000.0, 600.0, 1000.0) < 2.3);
    }

    #[test]
    fn a_leg_turns_then_drives() {
        // A quarter turn at 3 rad/s, 10 rad/s² (π/6 + 0.3 s), then 1 m.
        let t = REQ.leg_s(std::f64::consts::FRAC_PI_2, 1000.0);
        assert!(
            close(t, std::f64::consts::FRAC_PI_2 / 3.0 + 0.3 + 2.5),
            "{t}"
        );
    }

    #[test]
    fn the_required_limits_come_from_the_spec_in_its_units() {
        let r = RobotLimits {
            speed_mm_s: 400.0,
            accel_mm_s2: 800.0,
            rot_speed_mrad_s: 2000.0,
            rot_accel_mrad_s2: 5000.0,
            turn_in_place_mrad: 300.0,
        };
        assert_eq!(
            Limits::required(&r),
            Limits {
                speed_mm_s: 400.0,
                accel_mm_s2: 800.0,
                rot_speed_rad_s: 2.0,
                rot_accel_rad_s2: 5.0,
            }
        );
    }

    fn order(t_us: f64, message: Message, answer: Option<Message>) -> Order {
        Order {
            t_us,
            message,
            answer,
        }
    }

    fn ack(i: Instruction) -> Option<Message> {
        Some(
            Ack {
                instruction: i.code(),
            }
            .into(),
        )
    }

    #[test]
    fn only_acknowledged_limit_orders_change_the_limits_from_their_time_on() {
        let speed = SetSpeedLimits {
            linear_mm_s: 250,
            angular_mrad_s: 1000,
        };
        let accel = SetAccelLimits {
            linear_mm_s2: 2000,
            angular_mrad_s2: 4000,
        };
        let refused = Some(
            Nack {
                instruction: Instruction::SetAccelLimits.code(),
                error: NackCode::OutOfRange,
            }
            .into(),
        );
        let orders = [
            order(
                100.0,
                Goto { x_mm: 1, y_mm: 2 }.into(),
                ack(Instruction::Goto),
            ),
            order(200.0, speed.into(), ack(Instruction::SetSpeedLimits)),
            order(300.0, accel.into(), refused),
            order(400.0, accel.into(), None),
            order(500.0, accel.into(), ack(Instruction::SetAccelLimits)),
        ];
        let s = Schedule::new(REQ, &orders);
        assert_eq!(s.at(150.0), REQ);
        assert_eq!(s.at(200.0), REQ, "an order counts after it is on the wire");
        let slow = Limits {
            speed_mm_s: 250.0,
            rot_speed_rad_s: 1.0,
            ..REQ
        };
        assert_eq!(s.at(201.0), slow);
        assert_eq!(
            s.at(450.0),
            slow,
            "refused and unanswered orders change nothing"
        );
        assert_eq!(
            s.at(501.0),
            Limits {
                accel_mm_s2: 2000.0,
                rot_accel_rad_s2: 4.0,
                ..slow
            }
        );
    }
}
