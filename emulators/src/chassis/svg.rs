//! The picture of a motion run: an SVG of the table, to scale, with what happened on it.
//!
//! One SVG user unit is one millimetre. The table is drawn in the chassis's frame (origin at
//! the bottom-left corner, x along the long side to the right, y up, headings counter-clockwise
//! from +x): everything on the table sits in one `<g class="table-frame">` whose transform
//! (`matrix(1 0 0 -1 0 table_y_mm)`) flips y, so the numbers in its elements are table
//! millimetres; the texts (tick labels, waypoint numbers, the legend) sit outside it, at
//! [`to_svg`] of their table point, which is the same map.
//!
//! What it draws, each with a class a test can count:
//! - the table's borders, the walls of the chassis model (`rect.table`), and the limit the
//!   axle centre can reach with the robot's footprint (`rect.reach`, dashed);
//! - a grid and axes with a labelled tick every [`TICK_MM`] (`text.tick`), the origin marked;
//! - rectangular obstacles (`rect.obstacle`), if any;
//! - the traces in the order given, each a `<polyline class="trace" data-label=...>`, solid or
//!   dashed (draw the ground truth first, wide, and the odometry after it, thin and dashed, so
//!   the odometry stays visible where it lies on the truth);
//! - the ordered waypoints, each a `circle.target` numbered by a `text.target-label`, joined
//!   in order from the start by a dotted `polyline.plan`;
//! - the start and end poses: the robot's footprint and an arrow along its heading
//!   (`g.pose` with `data-label` `start` / `end`);
//! - a legend on the right (`g.legend-entry`, one per thing drawn).
//!
//! A pure function of its input: the same [`Picture`] gives the same text.

use core::fmt::Write as _;

use super::GroundPose;

/// Distance between labelled ticks (mm).
pub const TICK_MM: f64 = 500.0;
/// Distance between the faint grid lines (mm).
pub const MINOR_TICK_MM: f64 = 100.0;
/// Room around the table in the SVG (mm): left (tick labels, y title), right (legend), top,
/// bottom (tick labels, x title).
pub const MARGIN_MM: Margins = Margins {
    left: 190.0,
    right: 820.0,
    top: 110.0,
    bottom: 170.0,
};
/// Screen pixels per millimetre of the `width` / `height` the SVG asks for.
pub const PX_PER_MM: f64 = 1.0 / 3.0;

/// Room around the table.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Margins {
    /// Left of the table (mm).
    pub left: f64,
    /// Right of it.
    pub right: f64,
    /// Above it.
    pub top: f64,
    /// Below it.
    pub bottom: f64,
}

/// How a trace is stroked.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Stroke {
    /// A wide solid line (14 mm): for the ground truth, drawn first.
    Solid,
    /// A thin dashed line (5 mm): for a trace drawn over another one, e.g. the odometry.
    Dashed,
}

/// One trajectory to draw: points in table millimetres.
#[derive(Debug, Clone, Copy)]
pub struct Trace<'a> {
    /// Name (an SVG `<title>` and the legend).
    pub label: &'a str,
    /// Stroke colour (any SVG colour).
    pub colour: &'a str,
    /// Solid or dashed.
    pub stroke: Stroke,
    /// The points, in order.
    pub points: &'a [(f64, f64)],
}

/// An axis-aligned rectangle on the table that the robot must not enter (mm).
#[derive(Debug, Clone, Copy)]
pub struct Obstacle<'a> {
    /// Name (its `<title>`).
    pub label: &'a str,
    /// Left edge (x, mm).
    pub x_mm: f64,
    /// Bottom edge (y, mm).
    pub y_mm: f64,
    /// Width along x (mm).
    pub width_mm: f64,
    /// Height along y (mm).
    pub height_mm: f64,
}

/// Everything the picture shows.
#[derive(Debug, Clone, Copy)]
pub struct Picture<'a> {
    /// Table length (mm, along x).
    pub table_x_mm: f64,
    /// Table width (mm, along y).
    pub table_y_mm: f64,
    /// The robot's footprint radius around its axle centre (mm): the start and end poses are
    /// drawn this size, and the reach of the axle centre is the table inset by it (0: neither).
    pub robot_radius_mm: f64,
    /// Obstacles on the table (the borders are always drawn).
    pub obstacles: &'a [Obstacle<'a>],
    /// Trajectories, drawn in this order (later ones on top).
    pub traces: &'a [Trace<'a>],
    /// The waypoints, in the order they were ordered (numbered from 1).
    pub waypoints: &'a [(f64, f64)],
    /// Where the robot started.
    pub start: Option<GroundPose>,
    /// Where it ended.
    pub end: Option<GroundPose>,
}

/// Where table point `(x, y)` (mm) lands in the SVG's user units (1 unit = 1 mm, y down, the
/// table's top-left corner at `(0, 0)`): the transform of `g.table-frame`.
pub fn to_svg(table_y_mm: f64, (x, y): (f64, f64)) -> (f64, f64) {
    (x, table_y_mm - y)
}

const WAYPOINT_COLOUR: &str = "crimson";
const START_COLOUR: &str = "seagreen";
const END_COLOUR: &str = "purple";
const FONT: &str = r#"font-family="sans-serif""#;

/// The SVG of `p`.
pub fn render(p: &Picture<'_>) -> String {
    let (w, h) = (p.table_x_mm, p.table_y_mm);
    let m = MARGIN_MM;
    let (vw, vh) = (m.left + w + m.right, m.top + h + m.bottom);
    let mut s = String::new();
    let _ = writeln!(
        s,
        r#"<svg xmlns="http://www.w3.org/2000/svg" viewBox="{} {} {} {}" width="{:.0}" height="{:.0}" {FONT}>"#,
        -m.left,
        -m.top,
        vw,
        vh,
        vw * PX_PER_MM,
        vh * PX_PER_MM,
    );
    let _ = writeln!(
        s,
        r#"<rect class="background" x="{}" y="{}" width="{vw}" height="{vh}" fill="white"/>"#,
        -m.left, -m.top
    );
    let _ = writeln!(
        s,
        r#"<text class="caption" x="0" y="-40" font-size="44">Table {w} × {h} mm, origin at the bottom-left corner, y up, headings counter-clockwise from +x</text>"#
    );

    // Everything on the table, in table millimetres.
    let _ = writeln!(
        s,
        r#"<g class="table-frame" transform="matrix(1 0 0 -1 0 {})">"#,
        fmt_num(h)
    );
    let _ = writeln!(
        s,
        "<rect class=\"table-surface\" x=\"0\" y=\"0\" width=\"{w}\" height=\"{h}\" fill=\"#fbfaf4\"/>"
    );
    grid(&mut s, w, h);
    for o in p.obstacles {
        let _ = writeln!(
            s,
            "<rect class=\"obstacle\" x=\"{:.1}\" y=\"{:.1}\" width=\"{:.1}\" height=\"{:.1}\" fill=\"#8a8a8a\" fill-opacity=\"0.6\" stroke=\"#444\" stroke-width=\"4\"><title>{}</title></rect>",
            o.x_mm,
            o.y_mm,
            o.width_mm,
            o.height_mm,
            escape(o.label)
        );
    }
    let r = p.robot_radius_mm;
    if r > 0.0 && 2.0 * r < w && 2.0 * r < h {
        let _ = writeln!(
            s,
            "<rect class=\"reach\" x=\"{r}\" y=\"{r}\" width=\"{}\" height=\"{}\" fill=\"none\" stroke=\"#999\" stroke-width=\"4\" stroke-dasharray=\"20 14\"><title>reach of the axle centre ({r} mm footprint)</title></rect>",
            w - 2.0 * r,
            h - 2.0 * r
        );
    }
    let _ = writeln!(
        s,
        r#"<rect class="table" x="0" y="0" width="{w}" height="{h}" fill="none" stroke="black" stroke-width="10"><title>table borders (walls)</title></rect>"#
    );
    origin(&mut s);
    if !p.waypoints.is_empty() {
        let _ = write!(
            s,
            "<polyline class=\"plan\" fill=\"none\" stroke=\"{WAYPOINT_COLOUR}\" stroke-opacity=\"0.5\" stroke-width=\"3\" stroke-dasharray=\"4 12\" points=\""
        );
        if let Some(st) = p.start {
            let _ = write!(s, "{:.1},{:.1} ", st.x_mm, st.y_mm);
        }
        for &(x, y) in p.waypoints {
            let _ = write!(s, "{x:.1},{y:.1} ");
        }
        let _ = writeln!(s, r#""><title>the waypoints in order</title></polyline>"#);
    }
    for t in p.traces {
        let style = match t.stroke {
            Stroke::Solid => r#"stroke-width="14" stroke-opacity="0.8""#,
            Stroke::Dashed => r#"stroke-width="5" stroke-dasharray="24 14""#,
        };
        let _ = write!(
            s,
            r#"<polyline class="trace" data-label="{}" fill="none" stroke="{}" {style} stroke-linejoin="round" stroke-linecap="round" points=""#,
            escape(t.label),
            escape(t.colour)
        );
        let mut last: Option<(f64, f64)> = None;
        for (i, &(x, y)) in t.points.iter().enumerate() {
            let far = last.is_none_or(|(lx, ly)| (x - lx).hypot(y - ly) >= 0.5);
            if far || i + 1 == t.points.len() {
                let _ = write!(s, "{x:.1},{y:.1} ");
                last = Some((x, y));
            }
        }
        let _ = writeln!(s, r#""><title>{}</title></polyline>"#, escape(t.label));
    }
    for (i, &(x, y)) in p.waypoints.iter().enumerate() {
        let _ = writeln!(
            s,
            r#"<circle class="target" cx="{x:.1}" cy="{y:.1}" r="30" fill="none" stroke="{WAYPOINT_COLOUR}" stroke-width="6"><title>waypoint {}: ({x:.1}, {y:.1}) mm</title></circle>"#,
            i + 1
        );
    }
    for (label, pose, colour) in [("start", p.start, START_COLOUR), ("end", p.end, END_COLOUR)] {
        if let Some(pose) = pose {
            pose_marker(&mut s, label, pose, r, colour);
        }
    }
    s.push_str("</g>\n");

    // Texts, in SVG units (not mirrored).
    ticks(&mut s, w, h);
    for (i, &(x, y)) in p.waypoints.iter().enumerate() {
        // Up and right of the waypoint, or left / below it near the east / north border.
        let (dx, anchor) = if x + 120.0 > w {
            (-38.0, "end")
        } else {
            (38.0, "start")
        };
        let dy = if y + 100.0 > h { -76.0 } else { 38.0 };
        let (sx, sy) = to_svg(h, (x + dx, y + dy));
        let _ = writeln!(
            s,
            r#"<text class="target-label" x="{sx:.1}" y="{sy:.1}" font-size="48" font-weight="bold" text-anchor="{anchor}" fill="{WAYPOINT_COLOUR}">{}</text>"#,
            i + 1
        );
    }
    let below = r.max(30.0) + 60.0;
    for (label, pose, colour, dy) in [
        ("start", p.start, START_COLOUR, -below),
        ("end", p.end, END_COLOUR, below - 30.0),
    ] {
        if let Some(pose) = pose {
            let (sx, sy) = to_svg(h, (pose.x_mm, pose.y_mm + dy));
            let _ = writeln!(
                s,
                r#"<text class="pose-label" x="{sx:.1}" y="{sy:.1}" font-size="40" text-anchor="middle" fill="{colour}">{label}</text>"#
            );
        }
    }
    legend(&mut s, p);
    s.push_str("</svg>\n");
    s
}

/// Faint lines every [`MINOR_TICK_MM`], stronger ones every [`TICK_MM`] (table frame).
fn grid(s: &mut String, w: f64, h: f64) {
    for (step, colour) in [(MINOR_TICK_MM, "#efefe8"), (TICK_MM, "#d4d4cc")] {
        let _ = write!(
            s,
            r#"<path class="grid" fill="none" stroke="{colour}" stroke-width="3" d=""#
        );
        for x in steps(step, w) {
            let _ = write!(s, "M{} 0V{} ", fmt_num(x), fmt_num(h));
        }
        for y in steps(step, h) {
            let _ = write!(s, "M0 {}H{} ", fmt_num(y), fmt_num(w));
        }
        s.push_str("\"/>\n");
    }
}

/// The origin: a dot on the corner, and x and y arrows just inside it (table frame).
fn origin(s: &mut String) {
    let _ = writeln!(
        s,
        r#"<g class="origin" stroke="black" stroke-width="6" fill="black"><title>origin (0, 0); x to the right, y up</title><circle cx="0" cy="0" r="16"/><path d="M60 60H330M60 60V330" fill="none"/><path d="M360 60L326 44L326 76Z M60 360L44 326L76 326Z" stroke="none"/></g>"#
    );
}

/// Tick marks and labels along the bottom and left borders, and the axis titles (SVG units).
fn ticks(s: &mut String, w: f64, h: f64) {
    let mut marks = String::new();
    for x in steps(TICK_MM, w) {
        let _ = write!(marks, "M{} {}v24 ", fmt_num(x), fmt_num(h));
        let _ = writeln!(
            s,
            r#"<text class="tick" data-axis="x" x="{}" y="{}" font-size="40" text-anchor="middle">{}</text>"#,
            fmt_num(x),
            fmt_num(h + 70.0),
            fmt_num(x)
        );
    }
    for y in steps(TICK_MM, h) {
        let (_, sy) = to_svg(h, (0.0, y));
        let _ = write!(marks, "M0 {}h-24 ", fmt_num(sy));
        let _ = writeln!(
            s,
            r#"<text class="tick" data-axis="y" x="-36" y="{}" font-size="40" text-anchor="end">{}</text>"#,
            fmt_num(sy + 14.0),
            fmt_num(y)
        );
    }
    let _ = writeln!(
        s,
        r#"<path class="tick-marks" fill="none" stroke="black" stroke-width="4" d="{}"/>"#,
        marks.trim_end()
    );
    for (label, (x, y)) in [("x", (380.0, 40.0)), ("y", (40.0, 380.0))] {
        let (sx, sy) = to_svg(h, (x, y));
        let _ = writeln!(
            s,
            r#"<text class="origin-label" x="{sx:.1}" y="{sy:.1}" font-size="44" font-style="italic">{label}</text>"#
        );
    }
    let _ = writeln!(
        s,
        r#"<text class="axis-title" x="{}" y="{}" font-size="44" text-anchor="middle">x (mm)</text>"#,
        fmt_num(w / 2.0),
        fmt_num(h + 140.0)
    );
    let _ = writeln!(
        s,
        r#"<text class="axis-title" x="0" y="0" font-size="44" text-anchor="middle" transform="translate(-150 {}) rotate(-90)">y (mm)</text>"#,
        fmt_num(h / 2.0)
    );
}

/// The robot's footprint at `pose` and an arrow along its heading (table frame).
fn pose_marker(s: &mut String, label: &str, pose: GroundPose, radius: f64, colour: &str) {
    // The start is a tinted disc, the end a dashed circle: both show where they coincide.
    let outline = if label == "start" {
        format!(r#"fill="{colour}" fill-opacity="0.12" stroke-width="3""#)
    } else {
        r#"stroke-dasharray="16 10""#.to_string()
    };
    let (x, y) = (pose.x_mm, pose.y_mm);
    let r = radius.max(30.0);
    let (c, sn) = (pose.theta_rad.cos(), pose.theta_rad.sin());
    let tip = (x + r * c, y + r * sn);
    // The arrowhead: 40 mm long, 24 mm either side.
    let back = (tip.0 - 40.0 * c, tip.1 - 40.0 * sn);
    let side = (-sn * 24.0, c * 24.0);
    let _ = writeln!(
        s,
        r#"<g class="pose" data-label="{label}" stroke="{colour}" fill="none" stroke-width="6"><title>{label}: ({x:.1}, {y:.1}) mm, {:.0} mrad</title><circle cx="{x:.1}" cy="{y:.1}" r="{r:.1}" {outline}/><line x1="{x:.1}" y1="{y:.1}" x2="{:.1}" y2="{:.1}"/><polygon points="{:.1},{:.1} {:.1},{:.1} {:.1},{:.1}" fill="{colour}" stroke="none"/></g>"#,
        pose.theta_rad * 1000.0,
        back.0,
        back.1,
        tip.0,
        tip.1,
        back.0 + side.0,
        back.1 + side.1,
        back.0 - side.0,
        back.1 - side.1,
    );
}

/// The legend, right of the table (SVG units): one entry per kind of thing drawn.
fn legend(s: &mut String, p: &Picture<'_>) {
    let x0 = p.table_x_mm + 70.0;
    let mut y = 40.0;
    let mut entry = |s: &mut String, sample: String, text: &str| {
        let _ = writeln!(
            s,
            r#"<g class="legend-entry" transform="translate({} {})">{sample}<text class="legend" x="120" y="14" font-size="38">{}</text></g>"#,
            fmt_num(x0),
            fmt_num(y),
            escape(text)
        );
        y += 70.0;
    };
    for t in p.traces {
        let style = match t.stroke {
            Stroke::Solid => r#"stroke-width="14" stroke-opacity="0.8""#,
            Stroke::Dashed => r#"stroke-width="5" stroke-dasharray="24 14""#,
        };
        entry(
            s,
            format!(
                r#"<line x1="0" y1="0" x2="100" y2="0" stroke="{}" {style}/>"#,
                escape(t.colour)
            ),
            t.label,
        );
    }
    if !p.waypoints.is_empty() {
        entry(
            s,
            format!(
                r#"<circle cx="50" cy="0" r="24" fill="none" stroke="{WAYPOINT_COLOUR}" stroke-width="6"/>"#
            ),
            "waypoints, in order",
        );
    }
    for (label, pose, colour, outline) in [
        (
            "start pose",
            p.start,
            START_COLOUR,
            format!(r#"fill="{START_COLOUR}" fill-opacity="0.12" stroke-width="3""#),
        ),
        (
            "end pose",
            p.end,
            END_COLOUR,
            r#"fill="none" stroke-width="6" stroke-dasharray="10 6""#.to_string(),
        ),
    ] {
        if pose.is_some() {
            entry(
                s,
                format!(
                    r#"<circle cx="50" cy="0" r="24" stroke="{colour}" {outline}/><line x1="50" y1="0" x2="74" y2="0" stroke="{colour}" stroke-width="6"/>"#
                ),
                label,
            );
        }
    }
    entry(
        s,
        r#"<line x1="0" y1="0" x2="100" y2="0" stroke="black" stroke-width="10"/>"#.into(),
        "table borders (walls)",
    );
    if p.robot_radius_mm > 0.0 {
        entry(
            s,
            r##"<line x1="0" y1="0" x2="100" y2="0" stroke="#999" stroke-width="4" stroke-dasharray="20 14"/>"##.into(),
            &format!("reach ({} mm footprint)", fmt_num(p.robot_radius_mm)),
        );
    }
    if !p.obstacles.is_empty() {
        entry(
            s,
            r##"<rect x="0" y="-20" width="100" height="40" fill="#8a8a8a" fill-opacity="0.6" stroke="#444" stroke-width="4"/>"##.into(),
            "obstacles",
        );
    }
}

/// `0, step, 2·step, … ≤ max` (within a micrometre).
fn steps(step: f64, max: f64) -> impl Iterator<Item = f64> {
    (0..)
        .map(move |i| f64::from(i) * step)
        .take_while(move |v| *v <= max + 1e-3)
}

/// A number without a needless `.0` (`500`, `1500`, `12.5`).
fn fmt_num(v: f64) -> String {
    if v.fract() == 0.0 && v.abs() < 1e15 {
        format!("{}", v as i64)
    } else {
        format!("{v:.1}")
    }
}

fn escape(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}
