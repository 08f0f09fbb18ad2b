//! The referee of a match (`[match]` scenarios, `kind = "match"` expectations): it judges
//! from the plant's ground truth (the chassis, the servos, the opponents' tracks) and the pins
//! the rig drives and reads (the start jack, the IA board's LEDs), never from what the IA
//! says about itself; the IA's log gives the report its action log and the IA's own score, a
//! cross-check.
//!
//! - [`rules`]: the rules file (start zone, stairs, elements, points: `specs/rules/2015.toml`);
//! - [`robot`]: the robot's footprint and tools (`[match.robot]`);
//! - [`table`]: the elements as the robot moves them;
//! - [`log`]: the IA's match log.
pub mod log;
pub mod robot;
pub mod rules;
pub mod table;

use rig_qemu::LogLine;
use run_format::game::{Contact, Element, Match, Pose, Track};
use run_format::report::{ms_to_ns, Assertion};
use run_format::Clock;
use strategy::Colour;

use crate::chassis_plant::TruthSample;
use crate::match_plant::MatchRecord;
use crate::match_spec::{ColourSpec, MatchSpec};
use crate::report::ServoSample;
use rules::Rules;
use table::Table;

/// The LEDs of `board_logic::ia::Leds`: running, ended, fault.
const LED_RUNNING: u8 = 4;
const LED_ENDED: u8 = 5;
const LED_FAULT: u8 = 6;

/// How the match must go (`kind = "match"`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MatchExpect {
    /// The "running" LED within this of the jack's pull, ms.
    pub start_within_ms: f64,
    /// The robot's centre out of its start zone within this of the jack, ms.
    pub leave_start_within_ms: f64,
    /// Largest motion after the rules' end of match (ground truth), mm.
    pub still_mm: f64,
    /// Most contacts with an opponent.
    pub max_contacts: usize,
    /// The match must end on a fault (an e-stop, a lost board), not on time.
    pub end_on_fault: bool,
    /// Least score (the referee's).
    pub min_score: u32,
    /// The IA's own score must equal the referee's.
    pub score_agrees: bool,
}

/// What the referee works from.
pub struct Input<'a> {
    /// The `[match]` table.
    pub spec: &'a MatchSpec,
    /// The rules.
    pub rules: &'a Rules,
    /// The chassis's ground truth.
    pub truth: &'a [TruthSample],
    /// The servos' positions on change.
    pub servos: &'a [ServoSample],
    /// What the match plant drove and saw.
    pub record: &'a MatchRecord,
    /// The IA board's log.
    pub ia_log: &'a [LogLine],
    /// The run's clock.
    pub clock: Clock,
    /// When the run ended (ns).
    pub run_end_ns: u64,
    /// The bus's frames.
    pub frames: &'a [crate::trace::TraceFrame],
    /// The motion board's address.
    pub motion_board: u8,
}

/// The poses the motion board reported and the points the IA sent it to, from the wire.
fn wire_poses(i: &Input<'_>) -> (Vec<Pose>, Vec<Pose>) {
    let (mut odometry, mut targets) = (Vec::new(), Vec::new());
    for f in i.frames.iter().filter(|f| !f.error) {
        let Ok(frame) = bus_protocol::Frame::decode(&f.bytes) else {
            continue;
        };
        let at = |x: i16, y: i16| Pose {
            t_ns: f.start_ns,
            x_mm: x.into(),
            y_mm: y.into(),
        };
        match frame.message {
            bus_protocol::Message::PoseReport(p) if frame.src.raw() == i.motion_board => {
                odometry.push(at(p.x_mm, p.y_mm))
            }
            bus_protocol::Message::Goto(g) if frame.dst.raw() == i.motion_board => {
                targets.push(at(g.x_mm, g.y_mm))
            }
            _ => {}
        }
    }
    (odometry, targets)
}

/// After a match that ended early (an e-stop, a lost board), the robot has this long to stop
/// before "nothing moves" is judged (ns).
pub const STOP_ALLOWANCE_NS: u64 = 1_000_000_000;

/// Ground truth sampling for the replay (ns).
const REPLAY_PERIOD_NS: u64 = 20_000_000;

/// The referee's verdict: the figures, the assertions of `expect`, and what it could not judge
/// (warnings).
pub fn judge(i: &Input<'_>, expect: Option<&MatchExpect>) -> (Match, Vec<Assertion>, Vec<String>) {
    let colour = match i.spec.colour {
        ColourSpec::Yellow => Colour::Yellow,
        ColourSpec::Green => Colour::Green,
    };
    let zone = match colour {
        Colour::Yellow => i.rules.start_zone,
        Colour::Green => i.rules.start_zone.mirrored(),
    };
    let account = log::read(i.ia_log);
    let jack = i.record.jack_pulled_ns();
    let end_of_match = jack.map(|j| j + i.rules.match_s * 1_000_000_000);
    let mechanics = &i.spec.robot;

    // The elements, stepped over the ground truth until the rules' end of match.
    let mut table = Table::new(i.rules, mechanics);
    let mut servo_at = std::collections::BTreeMap::new();
    let mut next_servo = 0;
    let mut left_zone = None;
    let mut contacts: Vec<Contact> = Vec::new();
    let mut in_contact: Vec<Option<usize>> = vec![None; i.spec.opponents.len()];
    let mut closest: Option<f64> = None;
    let mut robot_track = Vec::new();
    let mut next_replay = 0u64;
    for s in i.truth {
        let t_ns = s.t_us * 1000;
        while let Some(v) = i.servos.get(next_servo).filter(|v| v.t_us <= s.t_us) {
            servo_at.insert(v.id, v.position);
            next_servo += 1;
        }
        if end_of_match.is_none_or(|e| t_ns <= e) {
            table.step(t_ns, (s.x_mm, s.y_mm, s.theta_rad), |id| {
                servo_at.get(&id).copied()
            });
        }
        if left_zone.is_none() && jack.is_some() && !zone.contains(s.x_mm, s.y_mm) {
            left_zone = Some(t_ns);
        }
        for (k, o) in i.spec.opponents.iter().enumerate() {
            let Some((ox, oy)) = o.at(t_ns as f64 / 1e6) else {
                in_contact[k] = None;
                continue;
            };
            let d = (ox - s.x_mm).hypot(oy - s.y_mm);
            closest = Some(closest.map_or(d, |c: f64| c.min(d)));
            if d < mechanics.radius_mm + f64::from(o.radius_mm) {
                let c = *in_contact[k].get_or_insert_with(|| {
                    contacts.push(Contact {
                        opponent: o.name.clone(),
                        from_ns: t_ns,
                        until_ns: t_ns,
                        closest_mm: d,
                    });
                    contacts.len() - 1
                });
                contacts[c].until_ns = t_ns;
                contacts[c].closest_mm = contacts[c].closest_mm.min(d);
            } else {
                in_contact[k] = None;
            }
        }
        if t_ns >= next_replay {
            next_replay = t_ns + REPLAY_PERIOD_NS;
            robot_track.push(Pose {
                t_ns,
                x_mm: s.x_mm,
                y_mm: s.y_mm,
            });
        }
    }
    let points = table.score(i.rules, colour);
    let elements: Vec<Element> = table
        .pieces
        .iter()
        .zip(&points)
        .filter(|(p, pts)| p.moved_ns.is_some() || **pts > 0)
        .map(|(p, &pts)| Element {
            name: p.name.clone(),
            kind: p.kind.name().into(),
            x_mm: p.x_mm,
            y_mm: p.y_mm,
            closed: p.closed,
            moved_ns: p.moved_ns,
            points: pts,
        })
        .collect();
    let score = points.iter().sum();

    // Motion after the end (the rules' 90 s, or 1 s after an early end: the robot brakes),
    // and when it stopped for good.
    let last = i.truth.last();
    let ended = i.record.led_on_ns(LED_ENDED);
    let still_from = match (end_of_match, ended) {
        (Some(e), Some(x)) => Some(e.min(x + STOP_ALLOWANCE_NS)),
        (e, _) => e,
    };
    let moved_after_end = still_from.and_then(|e| {
        let at_end = i.truth.iter().find(|s| s.t_us * 1000 >= e)?;
        Some(
            i.truth
                .iter()
                .filter(|s| s.t_us >= at_end.t_us)
                .map(|s| (s.x_mm - at_end.x_mm).hypot(s.y_mm - at_end.y_mm))
                .fold(0.0, f64::max),
        )
    });
    let stopped_at = last.and_then(|l| {
        i.truth
            .iter()
            .rev()
            .find(|s| (s.x_mm - l.x_mm).hypot(s.y_mm - l.y_mm) > 1.0)
            .map(|s| s.t_us * 1000)
    });
    let started = i.record.led_on_ns(LED_RUNNING);
    let fault = i
        .record
        .leds
        .iter()
        .any(|(_, b)| *b != 0xFF && b & (1 << LED_FAULT) != 0);
    let opponents = i
        .spec
        .opponents
        .iter()
        .map(|o| Track {
            name: o.name.clone(),
            radius_mm: f64::from(o.radius_mm),
            points: i
                .record
                .opponents
                .iter()
                .filter_map(|(t, seen)| {
                    let k = i.spec.opponents.iter().position(|x| x.name == o.name)?;
                    let (x, y) = seen.get(k).copied().flatten()?;
                    Some(Pose {
                        t_ns: *t,
                        x_mm: x,
                        y_mm: y,
                    })
                })
                .collect(),
        })
        .collect();
    let (odometry, targets) = wire_poses(i);
    let table_view = run_format::game::TableView {
        size_mm: [
            f64::from(pathfinding::TABLE_X_MM),
            f64::from(pathfinding::TABLE_Y_MM),
        ],
        start_zone: [zone.x_mm[0], zone.y_mm[0], zone.x_mm[1], zone.y_mm[1]],
        obstacles: pathfinding::table2015::OBSTACLES
            .iter()
            .map(|r| [r.x0, r.y0, r.x1, r.y1].map(f64::from))
            .collect(),
    };
    let figures = Match {
        rules: i.rules.name.clone(),
        colour: match colour {
            Colour::Yellow => "yellow".into(),
            Colour::Green => "green".into(),
        },
        jack_pulled_ns: jack,
        started_ns: started,
        ended_ns: ended,
        ended_on_fault: fault,
        end_reason: account.end_reason.clone(),
        stopped_at_ns: stopped_at,
        moved_after_end_mm: moved_after_end,
        left_start_zone_ns: left_zone,
        score,
        ia_score: account.score,
        elements,
        contacts,
        closest_mm: closest,
        ia_cpu: account.cpu,
        actions: account.lines,
        opponents,
        robot: robot_track,
        table: table_view,
        odometry,
        targets,
    };
    // A run shorter than the match (a short variant) cannot judge its end.
    let mut warnings = Vec::new();
    let judge_end = match (end_of_match, figures.ended_ns) {
        (_, Some(_)) => true,
        (Some(e), None) if i.run_end_ns < e => {
            warnings.push(format!(
                "the run ended {:.1} s after the jack, before the match's {} s: its end (nothing moves, ended on time) is not judged",
                (i.run_end_ns - jack.unwrap_or(0)) as f64 / 1e9,
                i.rules.match_s
            ));
            false
        }
        _ => true,
    };
    let assertions = expect.map_or_else(Vec::new, |e| assertions(&figures, e, i.clock, judge_end));
    (figures, assertions, warnings)
}

fn assertions(m: &Match, e: &MatchExpect, clock: Clock, judge_end: bool) -> Vec<Assertion> {
    let since_jack = |t: Option<u64>| Some(t?.saturating_sub(m.jack_pulled_ns?));
    let mut out = Vec::new();
    let start = since_jack(m.started_ns);
    let limit = ms_to_ns(e.start_within_ms);
    out.push(Assertion::time(
        "match: started at the jack's pull (the IA's running LED, after the jack)".into(),
        start.is_some_and(|s| s <= limit),
        start,
        &[limit],
        clock,
    ));
    let left = since_jack(m.left_start_zone_ns);
    let limit = ms_to_ns(e.leave_start_within_ms);
    out.push(Assertion::time(
        "match: the robot left its start zone (ground truth, after the jack)".into(),
        left.is_some_and(|s| s <= limit),
        left,
        &[limit],
        clock,
    ));
    if !judge_end {
        out.extend(contacts_and_score(m, e));
        return out;
    }
    out.push(Assertion {
        name:
            "match: nothing moves after the end of the match (ground truth, from the jack + 90 s, or 1 s after an early end)"
                .into(),
        passed: m.moved_after_end_mm.is_some_and(|d| d <= e.still_mm),
        measured: m.moved_after_end_mm.into(),
        limit: e.still_mm.into(),
        unit: "mm".into(),
        clock: None,
    });
    let ended = since_jack(m.ended_ns);
    let by = ms_to_ns(90_000.0);
    let name = if e.end_on_fault {
        "match: ended on a fault (the IA's ended and fault LEDs)"
    } else {
        "match: ended on time, before 90 s (the IA's ended LED, after the jack)"
    };
    out.push(Assertion::time(
        name.into(),
        ended.is_some_and(|t| t <= by) && m.ended_on_fault == e.end_on_fault,
        ended,
        &[by],
        clock,
    ));
    out.extend(contacts_and_score(m, e));
    out
}

/// What any run of a match can judge: the contacts and the score so far.
fn contacts_and_score(m: &Match, e: &MatchExpect) -> Vec<Assertion> {
    let mut out = Vec::new();
    out.push(Assertion {
        name: "match: contacts with an opponent (ground truth)".into(),
        passed: m.contacts.len() <= e.max_contacts,
        measured: m.contacts.len().into(),
        limit: e.max_contacts.into(),
        unit: String::new(),
        clock: None,
    });
    // A score floor of 0 could not fail: the score is then a figure of the report only.
    if e.min_score > 0 {
        out.push(Assertion {
            name: format!("match: score by the referee ({})", m.rules),
            passed: m.score >= e.min_score,
            measured: m.score.into(),
            limit: e.min_score.into(),
            unit: "points".into(),
            clock: None,
        });
    }
    if e.score_agrees {
        out.push(Assertion {
            name: "match: the IA's own score agrees with the referee's".into(),
            passed: m.ia_score == Some(m.score),
            measured: m.ia_score.into(),
            limit: m.score.into(),
            unit: "points".into(),
            clock: None,
        });
    }
    out
}
