//! The legs (`goto`, `rotate_to`, `move_straight` stimuli) and the `motion` expectation: each
//! leg's time from its order on the wire until the chassis came to rest, against the
//! theoretical time the rig computes from the leg's geometry and the limits in force
//! ([`Schedule`]); odometry to target at arrival; ground truth past the target; ground truth
//! against odometry.
use bus_protocol::Message;

use super::common::{assertion, round, time_assertion, wrap, REST_MM, REST_RAD};
use super::figures::{Leg, StateLine};
use super::frames::BoardFrame;
use super::limits::Schedule;
use crate::chassis_plant::TruthSample;
use crate::motion_spec::MotionOrder;
use crate::report::Assertion;

/// What the legs are judged from.
pub struct Run<'a> {
    /// The spec's motion orders: (stimulus index, order), in time order.
    pub orders: &'a [(usize, MotionOrder)],
    /// When each stimulus went on the wire (µs).
    pub sent_us: &'a [u64],
    /// The end of the run (µs).
    pub end_us: u64,
    /// The chassis's start pose (mm, mm, rad).
    pub start: (f64, f64, f64),
    /// The chassis's ground truth.
    pub truth: &'a [TruthSample],
    /// The board's frames.
    pub frames: &'a [BoardFrame],
    /// The board's state changes, from its log.
    pub states: &'a [StateLine],
    /// The limits in force.
    pub limits: &'a Schedule,
}

/// A judged leg and its target point (none for a rotation).
pub struct JudgedLeg {
    /// The figures.
    pub leg: Leg,
    /// Where it goes (mm).
    pub point: Option<(f64, f64)>,
}

/// When the ground truth came to rest in `[from, until)`: the first sample from which every
/// later one of the window stays within [`REST_MM`] and [`REST_RAD`] of the last.
pub fn rest_since(truth: &[TruthSample], from: u64, until: u64) -> Option<u64> {
    let window: Vec<&TruthSample> = truth
        .iter()
        .filter(|s| s.t_us >= from && s.t_us < until)
        .collect();
    let last = *window.last()?;
    let near = |s: &TruthSample| {
        (s.x_mm - last.x_mm).hypot(s.y_mm - last.y_mm) <= REST_MM
            && (s.theta_rad - last.theta_rad).abs() <= REST_RAD
    };
    let moving = window.iter().rposition(|s| !near(s));
    window.get(moving.map_or(0, |i| i + 1)).map(|s| s.t_us)
}

fn truth_at(truth: &[TruthSample], t_us: u64) -> Option<&TruthSample> {
    truth.iter().min_by_key(|s| s.t_us.abs_diff(t_us))
}

/// Each leg the board did not refuse, judged from the pose it started from (the board's
/// odometry at the previous arrival, else the start pose).
pub fn legs(run: &Run) -> Vec<JudgedLeg> {
    let mut pose = run.start;
    let mut out = Vec::new();
    for (k, &(i, order)) in run.orders.iter().enumerate() {
        let Some(&sent) = run.sent_us.get(i) else {
            continue;
        };
        let until = run
            .orders
            .get(k + 1)
            .and_then(|(j, _)| run.sent_us.get(*j).copied())
            .unwrap_or(run.end_us);
        let code = order.message().instruction().code();
        let refused = run.frames.iter().any(|f| {
            f.t_us >= sent as f64
                && f.t_us < until as f64
                && matches!(&f.message, Message::Nack(n) if n.instruction == code)
        });
        if refused || !order.is_leg() {
            continue;
        }
        let limits = run.limits.at(sent as f64);
        // (turn, distance, target point, unit vector along the run)
        let (turn, distance, point, dir) = match order {
            MotionOrder::Goto(g) => {
                let (tx, ty) = (f64::from(g.x_mm), f64::from(g.y_mm));
                let (dx, dy) = (tx - pose.0, ty - pose.1);
                let d = dx.hypot(dy);
                let turn = wrap(dy.atan2(dx) - pose.2);
                (
                    turn,
                    d,
                    Some((tx, ty)),
                    (dx / d.max(1e-9), dy / d.max(1e-9)),
                )
            }
            MotionOrder::Straight(s) => {
                let d = f64::from(s.distance_mm);
                let (c, sn) = (pose.2.cos(), pose.2.sin());
                let sign = d.signum();
                (
                    0.0,
                    d,
                    Some((pose.0 + d * c, pose.1 + d * sn)),
                    (sign * c, sign * sn),
                )
            }
            MotionOrder::Rotate(r) => {
                let turn = wrap(f64::from(r.theta_mrad) / 1000.0 - pose.2);
                (turn, 0.0, None, (0.0, 0.0))
            }
            _ => continue,
        };
        let arrival = run
            .states
            .iter()
            .find(|s| s.t_us > sent && s.t_us < until && s.state == "arrived");
        let mut leg = Leg {
            stimulus: i,
            target: match (order, point) {
                (MotionOrder::Rotate(r), _) => format!("heading {} mrad", r.theta_mrad),
                (_, Some((x, y))) => format!("({x:.1}, {y:.1}) mm"),
                _ => String::new(),
            },
            time_ns: arrival
                .and_then(|_| rest_since(run.truth, sent, until))
                .map(|t| t.saturating_sub(sent) * 1000),
            board_time_ns: arrival.map(|a| a.t_us.saturating_sub(sent) * 1000),
            theoretical_ns: (limits.leg_s(turn, distance) * 1e9).round() as u64,
            final_error: None,
            overshoot_mm: None,
            truth_vs_odometry_mm: None,
        };
        if let Some(a) = arrival {
            leg.final_error = Some(match (order, point) {
                (MotionOrder::Rotate(r), _) => {
                    (wrap((a.theta_mrad - f64::from(r.theta_mrad)) / 1000.0) * 1000.0).abs()
                }
                (_, Some((x, y))) => (a.x_mm - x).hypot(a.y_mm - y),
                _ => 0.0,
            });
            leg.truth_vs_odometry_mm =
                truth_at(run.truth, a.t_us).map(|t| (t.x_mm - a.x_mm).hypot(t.y_mm - a.y_mm));
            pose = (a.x_mm, a.y_mm, a.theta_mrad / 1000.0);
        }
        if let Some((x, y)) = point {
            leg.overshoot_mm = run
                .truth
                .iter()
                .filter(|s| s.t_us >= sent && s.t_us < until)
                .map(|s| (s.x_mm - x) * dir.0 + (s.y_mm - y) * dir.1)
                .fold(None, |m: Option<f64>, v| Some(m.map_or(v, |m| m.max(v))))
                .map(|v| v.max(0.0));
        }
        out.push(JudgedLeg { leg, point });
    }
    out
}

/// The `motion` expectation's limits.
#[derive(Debug, Clone, Copy)]
pub struct Tolerances {
    /// Odometry to target at arrival (mm).
    pub final_mm: f64,
    /// Ground truth past the target (mm).
    pub overshoot_mm: f64,
    /// Time against the theoretical time (%).
    pub time_pct: f64,
    /// Ground truth against odometry at arrival (mm).
    pub truth_vs_odometry_mm: f64,
}

/// The `motion` expectation on each leg: it arrived, within `time_pct` of its theoretical time,
/// and the figures it has within their limits.
pub fn judge(legs: &[Leg], tol: &Tolerances) -> Vec<Assertion> {
    let mut out = Vec::new();
    for leg in legs {
        let s = leg.stimulus;
        let rotation = leg.target.starts_with("heading");
        let theoretical_ms = run_format::clock::ms(leg.theoretical_ns);
        let Some(t) = leg.time_ns.map(run_format::clock::ms) else {
            out.push(time_assertion(
                format!("stimulus {s}: arrives at {}", leg.target),
                false,
                "never arrived".into(),
                (leg.theoretical_ns as f64 * (1.0 + tol.time_pct / 100.0)).round() as u64,
            ));
            continue;
        };
        let off = (t / theoretical_ms - 1.0) * 100.0;
        out.push(assertion(
            format!(
                "stimulus {s}: time to {} ({t:.0} ms) against the profile's {:.0} ms at the limits in force",
                leg.target, theoretical_ms
            ),
            off.abs() <= tol.time_pct,
            round(off, 100.0).into(),
            tol.time_pct,
            "%",
        ));
        let figures = [
            (
                leg.final_error.filter(|_| !rotation),
                "odometry to target at arrival",
                tol.final_mm,
            ),
            (
                leg.overshoot_mm,
                "overshoot (ground truth)",
                tol.overshoot_mm,
            ),
            (
                leg.truth_vs_odometry_mm,
                "ground truth against odometry at arrival",
                tol.truth_vs_odometry_mm,
            ),
        ];
        for (value, what, limit) in figures {
            if let Some(v) = value {
                out.push(assertion(
                    format!("stimulus {s}: {what}"),
                    v < limit,
                    round(v, 1000.0).into(),
                    limit,
                    "mm",
                ));
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::motion_spec::{GotoSpec, RotateSpec, SpeedLimitsSpec};
    use crate::run::motion::frames::Order;
    use crate::run::motion::limits::tests::REQ;
    use bus_protocol::{Ack, Instruction, Nack, NackCode, SetSpeedLimits};

    fn sample(t_us: u64, x_mm: f64, y_mm: f64, theta_rad: f64) -> TruthSample {
        TruthSample {
            t_us,
            x_mm,
            y_mm,
            theta_rad,
        }
    }

    fn state(t_us: u64, state: &'static str, x_mm: f64, y_mm: f64, theta_mrad: f64) -> StateLine {
        StateLine {
            t_us,
            state,
            x_mm,
            y_mm,
            theta_mrad,
        }
    }

    /// A straight run along +x from 0 to `to` mm over `[t0, t1)` µs, then at rest until `end`,
    /// sampled every 2 ms.
    fn straight(t0: u64, t1: u64, end: u64, to: f64) -> Vec<TruthSample> {
        (t0..end)
            .step_by(2000)
            .map(|t| {
                let f = ((t - t0) as f64 / (t1 - t0) as f64).min(1.0);
                sample(t, to * f, 0.0, 0.0)
            })
            .collect()
    }

    fn goto(x_mm: i16, y_mm: i16) -> MotionOrder {
        MotionOrder::Goto(GotoSpec {
            board: 1,
            x_mm,
            y_mm,
        })
    }

    #[test]
    fn rest_is_the_first_sample_after_the_last_movement() {
        let truth = straight(0, 100_000, 200_000, 100.0);
        assert_eq!(rest_since(&truth, 0, 200_000), Some(100_000));
        // A window that ends while moving comes to rest only at its last sample.
        assert_eq!(rest_since(&truth, 0, 50_001), Some(50_000));
        assert_eq!(rest_since(&truth, 300_000, 400_000), None);
    }

    #[test]
    fn a_leg_is_timed_from_its_order_to_rest_against_the_limits_in_force() {
        // 1 m along +x, at rest 2.6 s after the order; the board said arrived at 2.65 s.
        let truth = straight(100_000, 2_700_000, 4_000_000, 1000.0);
        let states = [
            state(150_000, "moving", 0.0, 0.0, 0.0),
            state(2_750_000, "arrived", 1000.2, 0.1, 0.0),
        ];
        let orders = [(0, goto(1000, 0))];
        let schedule = Schedule::new(REQ, &[]);
        let run = Run {
            orders: &orders,
            sent_us: &[100_000],
            end_us: 4_000_000,
            start: (0.0, 0.0, 0.0),
            truth: &truth,
            frames: &[],
            states: &states,
            limits: &schedule,
        };
        let judged = legs(&run);
        assert_eq!(judged.len(), 1);
        let leg = &judged[0].leg;
        assert_eq!(judged[0].point, Some((1000.0, 0.0)));
        assert_eq!(leg.theoretical_ns, 2_500_000_000, "{leg:?}");
        assert_eq!(leg.time_ns, Some(2_600_000_000));
        assert_eq!(leg.board_time_ns, Some(2_650_000_000));
        assert!((leg.final_error.unwrap() - 0.2f64.hypot(0.1)).abs() < 1e-9);
        assert_eq!(leg.overshoot_mm, Some(0.0));
        // 2.6 s against 2.5 s: 4 % late, within 10 %, not within 3 %.
        let tol = |time_pct| Tolerances {
            final_mm: 1.0,
            overshoot_mm: 5.0,
            time_pct,
            truth_vs_odometry_mm: 2.0,
        };
        let a = judge(std::slice::from_ref(leg), &tol(10.0));
        assert!(a.iter().all(|a| a.passed), "{a:?}");
        assert_eq!(a[0].measured, serde_json::json!(4.0));
        let a = judge(std::slice::from_ref(leg), &tol(3.0));
        assert!(!a[0].passed && a[0].name.contains("time to"), "{a:?}");
    }

    #[test]
    fn a_robot_faster_than_required_fails_the_timing() {
        // The same metre at 600 mm/s (1000/600 + 0.6 s ≈ 2.27 s, the leg's real time), judged
        // at the required 500 mm/s (2.5 s): 9.3 % early, caught at 5 %.
        let t_rest = 100_000 + 2_266_667;
        let truth = straight(100_000, t_rest, 4_000_000, 1000.0);
        let states = [state(t_rest + 20_000, "arrived", 1000.0, 0.0, 0.0)];
        let orders = [(0, goto(1000, 0))];
        let schedule = Schedule::new(REQ, &[]);
        let run = Run {
            orders: &orders,
            sent_us: &[100_000],
            end_us: 4_000_000,
            start: (0.0, 0.0, 0.0),
            truth: &truth,
            frames: &[],
            states: &states,
            limits: &schedule,
        };
        let leg = legs(&run).remove(0).leg;
        let a = judge(
            &[leg],
            &Tolerances {
                final_mm: 1.0,
                overshoot_mm: 5.0,
                time_pct: 5.0,
                truth_vs_odometry_mm: 2.0,
            },
        );
        assert!(!a[0].passed, "{a:?}");
        assert!(a[0].measured.as_f64().unwrap() < -9.0, "{a:?}");
    }

    #[test]
    fn the_acknowledged_limits_the_ia_set_time_the_later_legs() {
        // SetSpeedLimits 250 mm/s, 1 rad/s at 50 ms, acknowledged; a quarter turn at 100 ms.
        let order = Order {
            t_us: 50_000.0,
            message: SetSpeedLimits {
                linear_mm_s: 250,
                angular_mrad_s: 1000,
            }
            .into(),
            answer: Some(
                Ack {
                    instruction: Instruction::SetSpeedLimits.code(),
                }
                .into(),
            ),
        };
        let schedule = Schedule::new(REQ, &[order]);
        let orders = [
            (
                0,
                MotionOrder::SpeedLimits(SpeedLimitsSpec {
                    board: 1,
                    linear_mm_s: 250,
                    angular_mrad_s: 1000,
                }),
            ),
            (
                1,
                MotionOrder::Rotate(RotateSpec {
                    board: 1,
                    theta_mrad: 1571,
                }),
            ),
        ];
        let run = Run {
            orders: &orders,
            sent_us: &[40_000, 100_000],
            end_us: 3_000_000,
            start: (0.0, 0.0, 0.0),
            truth: &[],
            frames: &[],
            states: &[],
            limits: &schedule,
        };
        let judged = legs(&run);
        assert_eq!(judged.len(), 1, "a limits order is no leg");
        let leg = &judged[0].leg;
        // π/2 at 1 rad/s, 10 rad/s²: 1.571 + 0.1 s.
        assert!(
            leg.theoretical_ns.abs_diff(1_671_000_000) < 1_000_000,
            "{leg:?}"
        );
        assert_eq!(judged[0].point, None);
        assert_eq!(leg.time_ns, None, "never arrived");
        let a = judge(
            std::slice::from_ref(leg),
            &Tolerances {
                final_mm: 1.0,
                overshoot_mm: 5.0,
                time_pct: 10.0,
                truth_vs_odometry_mm: 2.0,
            },
        );
        assert!(!a[0].passed && a[0].measured == "never arrived", "{a:?}");
    }

    #[test]
    fn a_refused_leg_is_not_judged_and_overshoot_is_measured_along_the_leg() {
        let nack = BoardFrame {
            t_us: 10_500.0,
            message: Nack {
                instruction: Instruction::Goto.code(),
                error: NackCode::OutOfRange,
            }
            .into(),
        };
        // Second leg: 100 mm along +x, passing the target by 3 mm before settling on it.
        let mut truth = straight(20_000, 400_000, 600_000, 103.0);
        truth.extend(
            (600_000..900_000)
                .step_by(2000)
                .map(|t| sample(t, 100.0, 0.0, 0.0)),
        );
        let states = [state(700_000, "arrived", 100.0, 0.0, 0.0)];
        let orders = [(0, goto(3100, 0)), (1, goto(100, 0))];
        let schedule = Schedule::new(REQ, &[]);
        let run = Run {
            orders: &orders,
            sent_us: &[10_000, 20_000],
            end_us: 900_000,
            start: (0.0, 0.0, 0.0),
            truth: &truth,
            frames: &[nack],
            states: &states,
            limits: &schedule,
        };
        let judged = legs(&run);
        assert_eq!(judged.len(), 1);
        assert_eq!(judged[0].leg.stimulus, 1);
        let o = judged[0].leg.overshoot_mm.unwrap();
        assert!((o - 3.0).abs() < 1e-9, "{o}");
        let a = judge(
            &[judged[0].leg.clone()],
            &Tolerances {
                final_mm: 1.0,
                overshoot_mm: 2.0,
                time_pct: 100.0,
                truth_vs_odometry_mm: 2.0,
            },
        );
        let over = a.iter().find(|a| a.name.contains("overshoot")).unwrap();
        assert!(!over.passed, "{a:?}");
    }
}
