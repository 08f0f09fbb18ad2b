//! The match replay of `report.html` (`report.json`'s `match`): the table to scale with its
//! obstacles and our start zone, the robot's planned path (the `Goto` targets on the wire),
//! its driven path as ground truth and as its odometry reported it, the opponents' tracks, the
//! elements where the match left them, a time slider that moves the robots, the action
//! timeline and the scores.
use std::fmt::Write as _;

use run_format::game::{Match, Pose};

use super::esc;

const JS: &str = include_str!("replay.js");

fn points(poses: &[Pose]) -> String {
    poses
        .iter()
        .map(|p| format!("{:.0},{:.0}", p.x_mm, p.y_mm))
        .collect::<Vec<_>>()
        .join(" ")
}

fn secs(ns: Option<u64>) -> String {
    ns.map_or("–".into(), |t| format!("{:.3} s", t as f64 / 1e9))
}

/// The section, or nothing for a run without a match.
pub fn section(h: &mut String, m: Option<&Match>) {
    let Some(m) = m else { return };
    let [w, hgt] = m.table.size_mm;
    let _ = write!(
        h,
        "<section id=\"match\">\n<h2>Match</h2>\n<div class=\"cards\">\n\
         <div class=\"card\"><div class=\"value\">{}</div><div class=\"label\">score (referee, {})</div></div>\n\
         <div class=\"card{}\"><div class=\"value\">{}</div><div class=\"label\">the IA's own score</div></div>\n\
         <div class=\"card\"><div class=\"value\">{}</div><div class=\"label\">jack pulled</div></div>\n\
         <div class=\"card{}\"><div class=\"value\">{}</div><div class=\"label\">ended ({})</div></div>\n\
         <div class=\"card\"><div class=\"value\">{}</div><div class=\"label\">left the start zone</div></div>\n\
         <div class=\"card{}\"><div class=\"value\">{}</div><div class=\"label\">contacts</div></div>\n</div>\n",
        m.score,
        esc(&m.rules),
        if m.ia_score.is_some_and(|s| s != m.score) { " bad" } else { "" },
        m.ia_score.map_or("–".into(), |s| s.to_string()),
        secs(m.jack_pulled_ns),
        if m.ended_on_fault { " bad" } else { "" },
        secs(m.ended_ns),
        esc(m.end_reason.as_deref().unwrap_or("not ended")),
        secs(m.left_start_zone_ns),
        if m.contacts.is_empty() { "" } else { " bad" },
        m.contacts.len(),
    );
    // The table, y up (the table's frame), in mm.
    let _ = write!(
        h,
        "<div class=\"replay\"><svg id=\"rp-svg\" viewBox=\"-20 -20 {} {}\" xmlns=\"http://www.w3.org/2000/svg\" role=\"img\" aria-label=\"match replay\">\n\
         <g transform=\"matrix(1 0 0 -1 0 {hgt})\">\n\
         <rect class=\"rp-table\" x=\"0\" y=\"0\" width=\"{w}\" height=\"{hgt}\"/>\n",
        w + 40.0,
        hgt + 40.0
    );
    let [x0, y0, x1, y1] = m.table.start_zone;
    let _ = writeln!(
        h,
        "<rect class=\"rp-zone\" x=\"{x0}\" y=\"{y0}\" width=\"{}\" height=\"{}\"/>",
        x1 - x0,
        y1 - y0
    );
    for [x0, y0, x1, y1] in &m.table.obstacles {
        let _ = writeln!(
            h,
            "<rect class=\"rp-obstacle\" x=\"{x0}\" y=\"{y0}\" width=\"{}\" height=\"{}\"/>",
            x1 - x0,
            y1 - y0
        );
    }
    for o in &m.opponents {
        let _ = writeln!(
            h,
            "<polyline class=\"rp-opp-track\" points=\"{}\"/>",
            points(&o.points)
        );
    }
    let _ = writeln!(
        h,
        "<polyline class=\"rp-planned\" points=\"{}\"/>\n<polyline class=\"rp-truth\" points=\"{}\"/>\n<polyline class=\"rp-odometry\" points=\"{}\"/>",
        points(&m.targets),
        points(&m.robot),
        points(&m.odometry)
    );
    for e in &m.elements {
        let _ = writeln!(
            h,
            "<circle class=\"rp-element{}\" cx=\"{:.0}\" cy=\"{:.0}\" r=\"35\"><title>{} ({}): {} points</title></circle>",
            if e.points > 0 { " scored" } else { "" },
            e.x_mm,
            e.y_mm,
            esc(&e.name),
            esc(&e.kind),
            e.points
        );
    }
    for (k, o) in m.opponents.iter().enumerate() {
        let _ = writeln!(
            h,
            "<circle class=\"rp-opp\" id=\"rp-opp-{k}\" r=\"{}\" cx=\"-1000\" cy=\"-1000\"><title>{}</title></circle>",
            o.radius_mm,
            esc(&o.name)
        );
    }
    h.push_str(
        "<circle class=\"rp-robot\" id=\"rp-robot\" r=\"150\" cx=\"-1000\" cy=\"-1000\"/>\n</g>\n</svg>\n",
    );
    let end_ns = m.robot.last().map_or(0, |p| p.t_ns);
    let _ = write!(
        h,
        "<div class=\"toolbar\"><input type=\"range\" id=\"rp-time\" min=\"0\" max=\"{}\" step=\"20\" value=\"0\" aria-label=\"match time\">\
         <span id=\"rp-t\" class=\"range\"></span></div>\n\
         <p class=\"legend\"><span class=\"sw rp-truth\"></span> driven (ground truth) \
         <span class=\"sw rp-odometry\"></span> driven (odometry, as reported) \
         <span class=\"sw rp-planned\"></span> planned (Goto targets) \
         <span class=\"sw rp-opp-track\"></span> opponents</p>\n</div>\n",
        end_ns / 1_000_000
    );
    h.push_str(
        "<table class=\"rp-actions\">\n<thead><tr><th>time</th><th>action</th><th>event</th><th>detail</th></tr></thead>\n<tbody>\n",
    );
    for a in &m.actions {
        let _ = writeln!(
            h,
            "<tr data-t=\"{}\"><td>{:.3} s</td><td>{}</td><td>{}</td><td>{}</td></tr>",
            a.t_ns / 1_000_000,
            a.t_ns as f64 / 1e9,
            esc(a.action.as_deref().unwrap_or("")),
            esc(&a.event),
            esc(&a.detail)
        );
    }
    h.push_str("</tbody>\n</table>\n");
    // The poses for the slider, ms and mm.
    let track = |p: &[Pose]| {
        p.iter()
            .map(|p| [(p.t_ns / 1_000_000) as f64, p.x_mm.round(), p.y_mm.round()])
            .collect::<Vec<_>>()
    };
    let data = serde_json::json!({
        "robot": track(&m.robot),
        "opponents": m.opponents.iter().map(|o| track(&o.points)).collect::<Vec<_>>(),
    });
    let json = data.to_string().replace("</", "<\\/");
    let _ = write!(
        h,
        "<script type=\"application/json\" id=\"match-data\">{json}</script>\n<script>\n{JS}</script>\n</section>\n"
    );
}
