//! Phase 4, motion scenarios: what the chassis's board reported (its `PoseReport`,
//! `MotionStatus` and `Nack` frames on the bus, and its `motion state=...` log lines with the
//! odometry in full precision), against the chassis's ground truth; the `motion`,
//! `turns-in-place`, `blocked` and `refused` expectations; `trajectory.csv`, `odometry.csv` and
//! `trajectory.svg`.
//!
//! Each judge is a unit of its own, with its tests: [`frames`] (what the wire says: the
//! board's frames, the IA's orders and the board's answers), [`limits`] (the limits in force and
//! the profile times, computed in the rig from the spec's `[chassis.limits]` and the
//! acknowledged `SetSpeedLimits` on the wire, never from the firmware's crates), [`legs`] (leg
//! timing and the `motion` expectation), [`contact`] (wall contact, the cause of a block),
//! [`blocked`], [`turns`] (turns in place) and [`refused`].
use bus_hub::WireEvent;
use bus_protocol::Message;
use emulators::chassis::svg;
use rig_qemu::LogLine;

use crate::chassis_plant::{ChassisPlant, TruthSample};
use crate::motion_spec::MotionOrder;
use crate::report::Assertion;
use crate::spec::{Expectation, Scenario};

mod blocked;
mod common;
mod contact;
mod figures;
mod frames;
mod legs;
mod limits;
mod refused;
mod turns;

pub use figures::{state_line, Leg, MotionFigures, StateLine};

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
    let spec = scenario.chassis.as_ref().expect("judged with a chassis");
    let frames = frames::board_frames(events, names, board_name);
    // The board's full-precision state lines from its log; a board whose log the rig cannot
    // read (a native board) is judged on what the wire says.
    let mut states: Vec<StateLine> = logs.iter().filter_map(state_line).collect();
    if logs.is_empty() {
        states = figures::states_on_the_wire(&frames);
    }
    let required = spec.limits();
    // The limits in force: the spec's, then each limits order the IA put on the wire to the
    // board and the board acknowledged.
    let schedule = limits::Schedule::new(
        limits::Limits::required(&required),
        &frames::orders_to(events, spec.board, &frames),
    );
    let orders: Vec<(usize, MotionOrder)> = scenario
        .stimuli
        .iter()
        .enumerate()
        .filter_map(|(i, s)| s.motion().map(|m| (i, m)))
        .collect();
    let judged = legs::legs(&legs::Run {
        orders: &orders,
        sent_us,
        end_us,
        start: (
            f64::from(spec.x_mm),
            f64::from(spec.y_mm),
            f64::from(spec.theta_mrad) / 1000.0,
        ),
        truth: &chassis.truth,
        frames: &frames,
        states: &states,
        limits: &schedule,
    });
    let targets: Vec<(f64, f64)> = judged.iter().filter_map(|j| j.point).collect();
    let mut figures = MotionFigures {
        legs: judged.into_iter().map(|j| j.leg).collect(),
        wall_contact_ms: contact::first_contact_ms(&chassis.contacts),
        blocked_reported_ms: blocked::first_report_ms(&frames),
        encoder_stuck_ms: chassis.stuck_since_us().map(|t| t as f64 / 1e3),
        states,
        svg: String::new(),
    };

    let mut assertions = Vec::new();
    let mut refusals = Vec::new();
    for exp in &scenario.expectations {
        match exp {
            Expectation::Motion {
                final_mm,
                overshoot_mm,
                time_pct,
                truth_vs_odometry_mm,
            } => assertions.extend(legs::judge(
                &figures.legs,
                &legs::Tolerances {
                    final_mm: *final_mm,
                    overshoot_mm: *overshoot_mm,
                    time_pct: *time_pct,
                    truth_vs_odometry_mm: *truth_vs_odometry_mm,
                },
            )),
            Expectation::Blocked { within_ms } => assertions.push(blocked::judge(
                contact::blocking_cause_ms(figures.encoder_stuck_ms, figures.wall_contact_ms),
                figures.blocked_reported_ms,
                *within_ms,
            )),
            Expectation::TurnsInPlace { stimulus, max_mm } => {
                let threshold = required.turn_in_place_mrad / 1000.0;
                let moved = match (
                    scenario.stimuli.get(*stimulus).and_then(|s| s.motion()),
                    sent_us.get(*stimulus),
                ) {
                    (Some(MotionOrder::Goto(g)), Some(&sent)) => turns::travel_until_facing(
                        &chassis.truth,
                        sent,
                        (f64::from(g.x_mm), f64::from(g.y_mm)),
                        threshold,
                    ),
                    _ => None,
                };
                assertions.push(turns::judge(*stimulus, moved, *max_mm, threshold));
            }
            Expectation::Refused { stimulus } => {
                let order = scenario.stimuli.get(*stimulus).and_then(|s| s.motion());
                let sent = sent_us.get(*stimulus).copied();
                let sent_order = order
                    .zip(sent)
                    .map(|(o, t)| (o.message().instruction().code(), t));
                refusals.push(refused::judge(*stimulus, sent_order, &frames));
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
