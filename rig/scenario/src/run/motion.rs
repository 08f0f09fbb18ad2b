//! Phase 4, motion scenarios: what the chassis's board reported (its `PoseReport`,
//! `MotionStatus` and `Nack` frames on the bus, and its `motion state=...` log lines with the
//! odometry in full precision), against the chassis's ground truth; the `motion`, `blocked`
//! and `refused` expectations; `trajectory.csv`, `odometry.csv` and `trajectory.svg`.
use bus_hub::WireEvent;
use bus_protocol::{Decoder, Frame, Message, MotionState, NackCode};
use emulators::chassis::svg;
use motion::loops::trapezoid_time;
use rig_qemu::LogLine;
use serde::Serialize;

use crate::chassis_plant::{ChassisPlant, TruthSample};
use crate::motion_spec::MotionOrder;
use crate::report::Assertion;
use crate::spec::{Expectation, Scenario};

/// A frame the board sent, with the wire end time of its last byte (µs).
struct BoardFrame {
    t_us: f64,
    message: Message,
}

/// The board's odometry at a state change, from its log (guest time, µs).
#[derive(Debug, Clone, Copy, Serialize)]
pub struct StateLine {
    /// Board time, µs.
    pub t_us: u64,
    /// `idle`, `moving`, `arrived`, `blocked`.
    pub state: &'static str,
    /// Odometry x (mm).
    pub x_mm: f64,
    /// Odometry y (mm).
    pub y_mm: f64,
    /// Odometry heading (mrad).
    pub theta_mrad: f64,
}

/// One judged leg.
#[derive(Debug, Clone, Serialize)]
pub struct Leg {
    /// Index of the stimulus.
    pub stimulus: usize,
    /// The target: (x, y) mm, or the heading (mrad) for a rotation.
    pub target: String,
    /// Time from the order on the wire until the chassis came to rest (ground truth: from then
    /// to the end of the leg it stays within [`REST_MM`] and [`REST_RAD`] of where it ends),
    /// ms; only for a leg the board reported arrived.
    pub time_ms: Option<f64>,
    /// The same as the board's log says it (its `motion state=arrived` line): a cross-check.
    pub board_time_ms: Option<f64>,
    /// The trapezoid's theoretical time, ms.
    pub theoretical_ms: f64,
    /// Odometry to target at arrival (mm; mrad for a rotation).
    pub final_error: Option<f64>,
    /// Ground truth past the target along the leg (mm).
    pub overshoot_mm: Option<f64>,
    /// Ground truth against odometry at arrival (mm).
    pub truth_vs_odometry_mm: Option<f64>,
}

/// The motion figures of a run (in `report.json`).
#[derive(Debug, Clone, Default, Serialize)]
pub struct MotionFigures {
    /// Each leg.
    pub legs: Vec<Leg>,
    /// First wall contact of the chassis (run time, ms).
    pub wall_contact_ms: Option<f64>,
    /// First `MotionStatus Blocked` on the wire (run time, ms).
    pub blocked_reported_ms: Option<f64>,
    /// When the stuck encoder stopped counting (run time, ms).
    pub encoder_stuck_ms: Option<f64>,
    /// The board's state changes with its odometry.
    pub states: Vec<StateLine>,
    /// The SVG of the run (written to `trajectory.svg`, not in `report.json`).
    #[serde(skip)]
    pub svg: String,
}

fn board_frames(events: &[WireEvent], names: &[String], board: &str) -> Vec<BoardFrame> {
    let mut dec = Decoder::new();
    let mut out = Vec::new();
    for e in events {
        if names.get(e.node.0 as usize).map(String::as_str) != Some(board) {
            continue;
        }
        let mut ev = dec.push(e.byte);
        while let Some(r) = ev {
            if let Ok(Frame { message, .. }) = r {
                out.push(BoardFrame {
                    t_us: e.end_ns as f64 / 1e3,
                    message,
                });
            }
            ev = dec.poll();
        }
    }
    out
}

/// Parses `motion state=<s> x_mm=<f> y_mm=<f> theta_mrad=<f>`.
pub fn state_line(line: &LogLine) -> Option<StateLine> {
    let rest = line.message.strip_prefix("motion ")?;
    let mut state = None;
    let (mut x, mut y, mut th) = (None, None, None);
    for kv in rest.split_whitespace() {
        let (k, v) = kv.split_once('=')?;
        match k {
            "state" => {
                state = ["idle", "moving", "arrived", "blocked"]
                    .into_iter()
                    .find(|s| *s == v)
            }
            "x_mm" => x = v.parse().ok(),
            "y_mm" => y = v.parse().ok(),
            "theta_mrad" => th = v.parse().ok(),
            _ => {}
        }
    }
    Some(StateLine {
        t_us: line.guest_us?,
        state: state?,
        x_mm: x?,
        y_mm: y?,
        theta_mrad: th?,
    })
}

fn wrap(a: f64) -> f64 {
    let tau = std::f64::consts::TAU;
    let a = (a + std::f64::consts::PI).rem_euclid(tau) - std::f64::consts::PI;
    if a <= -std::f64::consts::PI {
        a + tau
    } else {
        a
    }
}

/// How close to its final pose the chassis must stay to be at rest (mm, rad).
pub const REST_MM: f64 = 0.5;
/// See [`REST_MM`].
pub const REST_RAD: f64 = 0.002;

/// When the ground truth came to rest in `[from, until)`: the first sample from which every
/// later one of the window stays within [`REST_MM`] and [`REST_RAD`] of the last.
fn rest_since(truth: &[TruthSample], from: u64, until: u64) -> Option<u64> {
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

/// Everything about the motion of a run: figures, assertions, files' contents.
pub struct MotionResults {
    /// For `report.json`.
    pub figures: MotionFigures,
    /// One per checked figure.
    pub assertions: Vec<Assertion>,
    /// `trajectory.csv`: the ground truth.
    pub truth_csv: String,
    /// `odometry.csv`: the board's reports.
    pub odometry_csv: String,
}

/// Judges the motion of a run. `sent_us[i]` is when spec stimulus `i` went on the wire.
#[allow(clippy::too_many_arguments)]
pub fn judge(
    scenario: &Scenario,
    chassis: &ChassisPlant,
    events: &[WireEvent],
    names: &[String],
    board_name: &str,
    logs: &[LogLine],
    sent_us: &[u64],
    end_us: u64,
) -> MotionResults {
    // The limits in force: the firmware's defaults, then each configuration order the board
    // took (the same fold the board makes, `board_logic::mf::configured`).
    let mut cfg = motion::Config::DEFAULT;
    let frames = board_frames(events, names, board_name);
    let states: Vec<StateLine> = logs.iter().filter_map(state_line).collect();
    let spec = scenario.chassis.as_ref().expect("judged with a chassis");
    let mut pose = (
        f64::from(spec.x_mm),
        f64::from(spec.y_mm),
        f64::from(spec.theta_mrad) / 1000.0,
    );
    let mut legs = Vec::new();
    let mut targets = Vec::new();
    let orders: Vec<(usize, MotionOrder)> = scenario
        .stimuli
        .iter()
        .enumerate()
        .filter_map(|(i, s)| s.motion().map(|m| (i, m)))
        .collect();
    for (k, &(i, order)) in orders.iter().enumerate() {
        let Some(&sent) = sent_us.get(i) else {
            continue;
        };
        let until = orders
            .get(k + 1)
            .and_then(|(j, _)| sent_us.get(*j).copied())
            .unwrap_or(end_us);
        let refused = frames.iter().any(|f| {
            f.t_us >= sent as f64
                && f.t_us < until as f64
                && matches!(&f.message, Message::Nack(n) if n.instruction == order.message().instruction().code())
        });
        if refused {
            continue;
        }
        if !order.is_leg() {
            if let Some(Ok(new)) = board_logic::mf::configured(cfg, &order.message()) {
                if new.validate().is_ok() {
                    cfg = new;
                }
            }
            continue;
        }
        let arrival = states
            .iter()
            .find(|s| s.t_us > sent && s.t_us < until && s.state == "arrived");
        let (theoretical_s, target, dir) = match order {
            MotionOrder::Goto(g) => {
                let (tx, ty) = (f64::from(g.x_mm), f64::from(g.y_mm));
                let (dx, dy) = (tx - pose.0, ty - pose.1);
                let d = dx.hypot(dy);
                let turn = wrap(dy.atan2(dx) - pose.2).abs();
                let t = trapezoid_time(
                    turn as f32,
                    cfg.max_rot_speed_rad_s,
                    cfg.max_rot_accel_rad_s2,
                ) + trapezoid_time(d as f32, cfg.max_speed_mm_s, cfg.max_accel_mm_s2);
                (
                    f64::from(t),
                    Some((tx, ty)),
                    (dx / d.max(1e-9), dy / d.max(1e-9)),
                )
            }
            MotionOrder::Straight(s) => {
                let d = f64::from(s.distance_mm);
                let (c, sn) = (pose.2.cos(), pose.2.sin());
                let t = trapezoid_time(d as f32, cfg.max_speed_mm_s, cfg.max_accel_mm_s2);
                let sign = d.signum();
                (
                    f64::from(t),
                    Some((pose.0 + d * c, pose.1 + d * sn)),
                    (sign * c, sign * sn),
                )
            }
            MotionOrder::Rotate(r) => {
                let turn = wrap(f64::from(r.theta_mrad) / 1000.0 - pose.2).abs();
                let t = trapezoid_time(
                    turn as f32,
                    cfg.max_rot_speed_rad_s,
                    cfg.max_rot_accel_rad_s2,
                );
                (f64::from(t), None, (0.0, 0.0))
            }
            _ => continue,
        };
        let mut leg = Leg {
            stimulus: i,
            target: match (order, target) {
                (MotionOrder::Rotate(r), _) => format!("heading {} mrad", r.theta_mrad),
                (_, Some((x, y))) => format!("({x:.1}, {y:.1}) mm"),
                _ => String::new(),
            },
            time_ms: arrival
                .and_then(|_| rest_since(&chassis.truth, sent, until))
                .map(|t| t.saturating_sub(sent) as f64 / 1e3),
            board_time_ms: arrival.map(|a| (a.t_us - sent) as f64 / 1e3),
            theoretical_ms: theoretical_s * 1e3,
            final_error: None,
            overshoot_mm: None,
            truth_vs_odometry_mm: None,
        };
        if let Some(a) = arrival {
            leg.final_error = Some(match (order, target) {
                (MotionOrder::Rotate(r), _) => {
                    (wrap((a.theta_mrad - f64::from(r.theta_mrad)) / 1000.0) * 1000.0).abs()
                }
                (_, Some((x, y))) => (a.x_mm - x).hypot(a.y_mm - y),
                _ => 0.0,
            });
            leg.truth_vs_odometry_mm =
                truth_at(&chassis.truth, a.t_us).map(|t| (t.x_mm - a.x_mm).hypot(t.y_mm - a.y_mm));
            pose = (a.x_mm, a.y_mm, a.theta_mrad / 1000.0);
        }
        if let Some((x, y)) = target {
            targets.push((x, y));
            leg.overshoot_mm = chassis
                .truth
                .iter()
                .filter(|s| s.t_us >= sent && s.t_us < until)
                .map(|s| (s.x_mm - x) * dir.0 + (s.y_mm - y) * dir.1)
                .fold(None, |m: Option<f64>, v| Some(m.map_or(v, |m| m.max(v))))
                .map(|v| v.max(0.0));
        }
        legs.push(leg);
    }
    let blocked_reported = frames.iter().find(
        |f| matches!(&f.message, Message::MotionStatus(s) if s.state == MotionState::Blocked),
    );
    let wall_contact_ms = chassis.contacts.first().map(|&t| t as f64 / 1e3);
    let mut figures = MotionFigures {
        legs,
        wall_contact_ms,
        blocked_reported_ms: blocked_reported.map(|f| f.t_us / 1e3),
        encoder_stuck_ms: chassis.stuck_since_us().map(|t| t as f64 / 1e3),
        states,
        svg: String::new(),
    };

    let mut assertions = Vec::new();
    let mut refusals = Vec::new();
    let mut push = |name: String, passed: bool, measured: serde_json::Value, limit: f64, unit| {
        assertions.push(Assertion {
            name,
            passed,
            measured,
            limit: limit.into(),
            unit,
        })
    };
    for exp in &scenario.expectations {
        match exp {
            Expectation::Motion {
                final_mm,
                overshoot_mm,
                time_pct,
                truth_vs_odometry_mm,
            } => {
                for leg in &figures.legs {
                    let s = leg.stimulus;
                    let rotation = leg.target.starts_with("heading");
                    let Some(t) = leg.time_ms else {
                        push(
                            format!("stimulus {s}: arrives at {}", leg.target),
                            false,
                            "never arrived".into(),
                            leg.theoretical_ms * (1.0 + time_pct / 100.0),
                            "ms",
                        );
                        continue;
                    };
                    let off = (t / leg.theoretical_ms - 1.0) * 100.0;
                    push(
                        format!(
                            "stimulus {s}: time to {} against the trapezoid's {:.0} ms",
                            leg.target, leg.theoretical_ms
                        ),
                        off.abs() <= *time_pct,
                        ((off * 100.0).round() / 100.0).into(),
                        *time_pct,
                        "%",
                    );
                    if let Some(e) = leg.final_error.filter(|_| !rotation) {
                        push(
                            format!("stimulus {s}: odometry to target at arrival"),
                            e < *final_mm,
                            ((e * 1000.0).round() / 1000.0).into(),
                            *final_mm,
                            "mm",
                        );
                    }
                    if let Some(o) = leg.overshoot_mm {
                        push(
                            format!("stimulus {s}: overshoot (ground truth)"),
                            o < *overshoot_mm,
                            ((o * 1000.0).round() / 1000.0).into(),
                            *overshoot_mm,
                            "mm",
                        );
                    }
                    if let Some(d) = leg.truth_vs_odometry_mm {
                        push(
                            format!("stimulus {s}: ground truth against odometry at arrival"),
                            d < *truth_vs_odometry_mm,
                            ((d * 1000.0).round() / 1000.0).into(),
                            *truth_vs_odometry_mm,
                            "mm",
                        );
                    }
                }
            }
            Expectation::Blocked { within_ms } => {
                // A stuck encoder is the cause when there is one; else the wall.
                let reference = chassis
                    .stuck_since_us()
                    .map(|t| t as f64 / 1e3)
                    .or(figures.wall_contact_ms);
                let measured = match (reference, figures.blocked_reported_ms) {
                    (Some(c), Some(b)) if b >= c => Some(b - c),
                    _ => None,
                };
                push(
                    "blocked reported after the wall contact (or the stuck encoder)".into(),
                    measured.is_some_and(|m| m <= *within_ms),
                    measured.map_or_else(
                        || {
                            format!(
                                "contact {reference:?} ms, blocked reported {:?} ms",
                                figures.blocked_reported_ms
                            )
                            .into()
                        },
                        |m| ((m * 1000.0).round() / 1000.0).into(),
                    ),
                    *within_ms,
                    "ms",
                );
            }
            Expectation::TurnsInPlace { stimulus, max_mm } => {
                let moved = turn_in_place_travel(scenario, chassis, sent_us, *stimulus);
                push(
                    format!(
                        "stimulus {stimulus}: turns in place first (ground-truth travel until the heading is within {:.2} rad of the target's bearing)",
                        cfg.turn_in_place_threshold_rad
                    ),
                    moved.is_some_and(|m| m <= *max_mm),
                    moved.map_or("the heading never came round".into(), |m| {
                        ((m * 1000.0).round() / 1000.0).into()
                    }),
                    *max_mm,
                    "mm",
                );
            }
            Expectation::Refused { stimulus } => {
                let order = scenario.stimuli.get(*stimulus).and_then(|s| s.motion());
                let sent = sent_us.get(*stimulus).copied();
                let nack = match (order, sent) {
                    (Some(o), Some(sent)) => frames.iter().find(|f| {
                        f.t_us >= sent as f64
                            && matches!(&f.message, Message::Nack(n)
                                if n.instruction == o.message().instruction().code()
                                    && n.error == NackCode::OutOfRange)
                    }),
                    _ => None,
                };
                refusals.push(Assertion {
                    name: format!("stimulus {stimulus}: refused with Nack OutOfRange"),
                    passed: nack.is_some(),
                    measured: nack
                        .map_or("no Nack OutOfRange".to_string(), |f| f.message.to_string())
                        .into(),
                    limit: "Nack OutOfRange".into(),
                    unit: "",
                });
            }
            _ => {}
        }
    }

    assertions.extend(refusals);
    let truth_pts: Vec<(f64, f64)> = chassis.truth.iter().map(|s| (s.x_mm, s.y_mm)).collect();
    let mut odo_pts: Vec<(f64, f64)> = vec![(f64::from(spec.x_mm), f64::from(spec.y_mm))];
    let mut odometry_csv = String::from("t_us,source,x_mm,y_mm,theta_mrad\n");
    let mut rows: Vec<(f64, String, f64, f64, f64)> = frames
        .iter()
        .filter_map(|f| match &f.message {
            Message::PoseReport(p) => Some((
                f.t_us,
                "pose-report".to_string(),
                f64::from(p.x_mm),
                f64::from(p.y_mm),
                f64::from(p.theta_mrad),
            )),
            _ => None,
        })
        .collect();
    rows.extend(figures.states.iter().map(|s| {
        (
            s.t_us as f64,
            format!("log:{}", s.state),
            s.x_mm,
            s.y_mm,
            s.theta_mrad,
        )
    }));
    rows.sort_by(|a, b| a.0.total_cmp(&b.0));
    for (t, src, x, y, th) in &rows {
        odometry_csv.push_str(&format!("{t:.0},{src},{x:.3},{y:.3},{th:.3}\n"));
        odo_pts.push((*x, *y));
    }
    let mut truth_csv = String::from("t_us,x_mm,y_mm,theta_rad\n");
    for s in &chassis.truth {
        truth_csv.push_str(&format!(
            "{},{:.3},{:.3},{:.5}\n",
            s.t_us, s.x_mm, s.y_mm, s.theta_rad
        ));
    }
    let m = chassis.config_table();
    let pose = |s: &TruthSample| emulators::chassis::GroundPose {
        x_mm: s.x_mm,
        y_mm: s.y_mm,
        theta_rad: s.theta_rad,
    };
    figures.svg = svg::render(&svg::Picture {
        table_x_mm: m.0,
        table_y_mm: m.1,
        robot_radius_mm: spec.model_config().robot_radius_mm,
        obstacles: &[],
        traces: &[
            svg::Trace {
                label: "ground truth",
                colour: "steelblue",
                stroke: svg::Stroke::Solid,
                points: &truth_pts,
            },
            svg::Trace {
                label: "odometry (board reports)",
                colour: "darkorange",
                stroke: svg::Stroke::Dashed,
                points: &odo_pts,
            },
        ],
        waypoints: &targets,
        start: chassis.truth.first().map(pose),
        end: chassis.truth.last().map(pose),
    });
    MotionResults {
        figures,
        assertions,
        truth_csv,
        odometry_csv,
    }
}

/// Ground-truth distance travelled from the order of `goto` stimulus `i` until the heading
/// is within the turn-in-place threshold of the bearing to its target (`None`: never).
fn turn_in_place_travel(
    scenario: &Scenario,
    chassis: &ChassisPlant,
    sent_us: &[u64],
    i: usize,
) -> Option<f64> {
    let Some(MotionOrder::Goto(g)) = scenario.stimuli.get(i)?.motion() else {
        return None;
    };
    let sent = *sent_us.get(i)?;
    let threshold = f64::from(motion::Config::DEFAULT.turn_in_place_threshold_rad);
    let mut samples = chassis.truth.iter().filter(|s| s.t_us >= sent);
    let start = samples.next()?;
    let (tx, ty) = (f64::from(g.x_mm), f64::from(g.y_mm));
    for s in std::iter::once(start).chain(samples) {
        let bearing = (ty - s.y_mm).atan2(tx - s.x_mm);
        if wrap(bearing - s.theta_rad).abs() <= threshold {
            return Some((s.x_mm - start.x_mm).hypot(s.y_mm - start.y_mm));
        }
    }
    None
}
