//! The table as SVG: 1 user unit = 1 mm, Y up (flipped by one transform).
use pathfinding::{table2015, Map, Point};
use std::fmt::Write as _;
use strategy::{Colour, Step, Strategy};

const ELEMENTS_STANDS: [(i32, i32); 8] = [
    (90, 1800),
    (850, 1900),
    (850, 1800),
    (870, 645),
    (1300, 600),
    (1100, 230),
    (90, 150),
    (90, 250),
];
const ELEMENTS_CUPS: [(i32, i32); 3] = [(910, 1170), (250, 250), (1500, 350)];
const CLAPPERBOARDS: [i32; 3] = [320, 920, 2380];

fn polyline(out: &mut String, pts: &[Point], style: &str) {
    if pts.is_empty() {
        return;
    }
    let _ = write!(out, "<polyline {style} points=\"");
    let mut last = None;
    for p in pts {
        if last == Some(*p) {
            continue;
        }
        last = Some(*p);
        let _ = write!(out, "{},{} ", p.x, p.y);
    }
    out.push_str("\"/>\n");
}

/// The match's tracks, one point per tick.
pub struct Tracks<'a> {
    /// Our robot as the motion board reported it (what the brain was given).
    pub told: &'a [Point],
    /// Our robot's ground truth (the chassis).
    pub truth: &'a [Point],
    /// The opponent.
    pub opponent: &'a [Point],
    /// The waypoints we were sent to.
    pub waypoints: &'a [Point],
}

/// Renders the match.
pub fn render(map: &Map, colour: Colour, tracks: &Tracks<'_>, brain: &Strategy) -> String {
    let (truth, opp_track, waypoints) = (tracks.truth, tracks.opponent, tracks.waypoints);
    let mut s = String::new();
    s.push_str(
        "<svg xmlns=\"http://www.w3.org/2000/svg\" viewBox=\"-60 -60 3120 2120\" width=\"1200\" height=\"848\">\n\
         <rect x=\"-60\" y=\"-60\" width=\"3120\" height=\"2120\" fill=\"#333\"/>\n\
         <g transform=\"translate(0,2000) scale(1,-1)\">\n\
         <rect x=\"0\" y=\"0\" width=\"3000\" height=\"2000\" fill=\"#2a6ebb\"/>\n\
         <rect x=\"0\" y=\"800\" width=\"400\" height=\"400\" fill=\"#f2c500\"/>\n\
         <rect x=\"2600\" y=\"800\" width=\"400\" height=\"400\" fill=\"#3a9d23\"/>\n",
    );
    // Inflated obstacles (what the robot's centre avoids), then the real footprints.
    for r in map.obstacles().iter().skip(4) {
        let _ = writeln!(
            s,
            "<rect x=\"{}\" y=\"{}\" width=\"{}\" height=\"{}\" fill=\"none\" stroke=\"#ffffff\" stroke-opacity=\"0.5\" stroke-width=\"6\" stroke-dasharray=\"30 20\"/>",
            r.x0,
            r.y0,
            r.x1 - r.x0,
            r.y1 - r.y0
        );
    }
    let rr = map.robot_radius();
    let _ = writeln!(
        s,
        "<rect x=\"{rr}\" y=\"{rr}\" width=\"{}\" height=\"{}\" fill=\"none\" stroke=\"#ffffff\" stroke-opacity=\"0.5\" stroke-width=\"6\" stroke-dasharray=\"30 20\"/>",
        3000 - 2 * rr,
        2000 - 2 * rr
    );
    for r in table2015::OBSTACLES {
        let _ = writeln!(
            s,
            "<rect x=\"{}\" y=\"{}\" width=\"{}\" height=\"{}\" fill=\"#b22222\"/>",
            r.x0,
            r.y0,
            r.x1 - r.x0,
            r.y1 - r.y0
        );
    }
    // Game elements, both colours.
    for side in [Colour::Yellow, Colour::Green] {
        let fill = if side == Colour::Yellow {
            "#f2c500"
        } else {
            "#3a9d23"
        };
        for (x, y) in ELEMENTS_STANDS {
            let p = side.apply(Point::new(x, y));
            let _ = writeln!(s, "<circle cx=\"{}\" cy=\"{}\" r=\"30\" fill=\"{fill}\" stroke=\"#000\" stroke-width=\"4\"/>", p.x, p.y);
        }
        for x in CLAPPERBOARDS {
            let p = side.apply(Point::new(x, 0));
            let _ = writeln!(
                s,
                "<rect x=\"{}\" y=\"0\" width=\"160\" height=\"30\" fill=\"{fill}\"/>",
                p.x - 80
            );
        }
    }
    for (x, y) in ELEMENTS_CUPS
        .iter()
        .flat_map(|&(x, y)| [(x, y), (3000 - x, y)])
    {
        let _ = writeln!(s, "<circle cx=\"{x}\" cy=\"{y}\" r=\"48\" fill=\"#eeeeee\" stroke=\"#000\" stroke-width=\"4\"/>");
    }
    // Action start points and drive points.
    for a in brain.actions() {
        let p = colour.apply(a.def.start);
        let _ = writeln!(s, "<rect x=\"{}\" y=\"{}\" width=\"40\" height=\"40\" fill=\"none\" stroke=\"#ff00ff\" stroke-width=\"6\"/>", p.x - 20, p.y - 20);
        for st in a.def.steps {
            if let Step::Go(q) = st {
                let q = colour.apply(*q);
                let _ = writeln!(
                    s,
                    "<circle cx=\"{}\" cy=\"{}\" r=\"8\" fill=\"#ff00ff\"/>",
                    q.x, q.y
                );
            }
        }
    }
    polyline(
        &mut s,
        opp_track,
        "fill=\"none\" stroke=\"#ff4500\" stroke-width=\"10\" stroke-opacity=\"0.8\"",
    );
    polyline(
        &mut s,
        truth,
        "fill=\"none\" stroke=\"#ffffff\" stroke-width=\"12\"",
    );
    polyline(
        &mut s,
        tracks.told,
        "fill=\"none\" stroke=\"#000000\" stroke-width=\"4\" stroke-dasharray=\"16 12\"",
    );
    for w in waypoints {
        let _ = writeln!(s, "<circle cx=\"{}\" cy=\"{}\" r=\"18\" fill=\"none\" stroke=\"#00ffff\" stroke-width=\"6\"/>", w.x, w.y);
    }
    if let Some(p) = truth.last() {
        let _ = writeln!(s, "<circle cx=\"{}\" cy=\"{}\" r=\"{rr}\" fill=\"#ffffff\" fill-opacity=\"0.3\" stroke=\"#fff\" stroke-width=\"6\"/>", p.x, p.y);
    }
    if let Some(p) = opp_track.last() {
        let _ = writeln!(s, "<circle cx=\"{}\" cy=\"{}\" r=\"{}\" fill=\"#ff4500\" fill-opacity=\"0.3\" stroke=\"#ff4500\" stroke-width=\"6\"/>", p.x, p.y, crate::OPPONENT_RADIUS);
    }
    s.push_str("</g>\n");
    let _ = writeln!(
        s,
        "<text x=\"0\" y=\"-15\" font-family=\"sans-serif\" font-size=\"40\" fill=\"#fff\">score {} · white: our chassis, black: reported pose, cyan: waypoints, orange: opponent, magenta: action points, dashed: obstacles inflated by {rr} mm</text>",
        brain.score()
    );
    s.push_str("</svg>\n");
    s
}
