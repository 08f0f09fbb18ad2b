//! The picture of a motion run (`emulators::chassis::svg`): well-formed, to scale, everything
//! it promises drawn.

use emulators::chassis::svg::{self, Obstacle, Picture, Stroke, Trace};
use emulators::chassis::GroundPose;

const TRUTH: &[(f64, f64)] = &[(0.0, 0.0), (0.1, 0.0), (100.0, 50.0), (100.2, 50.0)];
const ODO: &[(f64, f64)] = &[(10.0, 10.0), (110.0, 60.0)];
const WAYPOINTS: &[(f64, f64)] = &[(2000.0, 700.0), (2000.0, 1700.0), (1000.0, 1700.0)];

fn picture(obstacles: &[Obstacle<'_>]) -> String {
    svg::render(&Picture {
        table_x_mm: 3000.0,
        table_y_mm: 2000.0,
        robot_radius_mm: 150.0,
        obstacles,
        traces: &[
            Trace {
                label: "ground <truth>",
                colour: "steelblue",
                stroke: Stroke::Solid,
                points: TRUTH,
            },
            Trace {
                label: "odometry",
                colour: "darkorange",
                stroke: Stroke::Dashed,
                points: ODO,
            },
        ],
        waypoints: WAYPOINTS,
        start: Some(GroundPose {
            x_mm: 1000.0,
            y_mm: 700.0,
            theta_rad: 0.0,
        }),
        end: Some(GroundPose {
            x_mm: 1000.0,
            y_mm: 700.0,
            theta_rad: core::f64::consts::FRAC_PI_2,
        }),
    })
}

/// The elements of `s` whose start tag has `class="class"`, as their attribute lists.
fn with_class<'s>(s: &'s str, class: &str) -> Vec<&'s str> {
    let needle = format!(r#"class="{class}""#);
    s.match_indices('<')
        .filter_map(|(i, _)| {
            let tag = &s[i..i + s[i..].find('>').unwrap()];
            tag.contains(&needle).then_some(tag)
        })
        .collect()
}

/// Attribute `name` of a start tag.
fn attr<'t>(tag: &'t str, name: &str) -> &'t str {
    let key = format!(r#" {name}=""#);
    let i = tag
        .find(&key)
        .unwrap_or_else(|| panic!("no {name} in {tag}"))
        + key.len();
    &tag[i..i + tag[i..].find('"').unwrap()]
}

fn num(tag: &str, name: &str) -> f64 {
    attr(tag, name).parse().unwrap()
}

/// Every start tag is closed, in order (a simple XML well-formedness check, enough for the
/// SVG this module writes: no comments, no CDATA, attributes without `<` or `>`).
fn assert_balanced(s: &str) {
    let mut open: Vec<&str> = Vec::new();
    let mut rest = s;
    while let Some(i) = rest.find('<') {
        let end = i + rest[i..].find('>').expect("unterminated tag");
        let tag = &rest[i + 1..end];
        if let Some(name) = tag.strip_prefix('/') {
            assert_eq!(open.pop(), Some(name.trim()), "closing {name}");
        } else if !tag.ends_with('/') {
            open.push(tag.split_whitespace().next().unwrap());
        }
        rest = &rest[end + 1..];
    }
    assert!(open.is_empty(), "left open: {open:?}");
}

#[test]
fn is_well_formed_and_escapes_labels() {
    let s = picture(&[]);
    assert!(s.starts_with("<svg") && s.trim_end().ends_with("</svg>"));
    assert_balanced(&s);
    assert!(s.contains("ground &lt;truth&gt;") && !s.contains("<truth>"));
    assert_eq!(s, picture(&[]), "a pure function of its input");
}

#[test]
fn the_table_is_to_scale_in_its_frame() {
    let s = picture(&[]);
    // One user unit per millimetre: the table is 3000 × 2000 units, the whole picture its
    // margins more, and the pixel size the same proportion.
    let table = with_class(&s, "table");
    assert_eq!(table.len(), 1);
    assert_eq!(
        (num(table[0], "width"), num(table[0], "height")),
        (3000.0, 2000.0)
    );
    let root = &s[..s.find('>').unwrap()];
    let vb: Vec<f64> = attr(root, "viewBox")
        .split(' ')
        .map(|v| v.parse().unwrap())
        .collect();
    let m = svg::MARGIN_MM;
    assert_eq!(
        vb,
        [
            -m.left,
            -m.top,
            3000.0 + m.left + m.right,
            2000.0 + m.top + m.bottom
        ]
    );
    let (w, h) = (num(root, "width"), num(root, "height"));
    assert!(((w / h) - vb[2] / vb[3]).abs() < 0.01, "{w} × {h} px");
    // The frame flips y: table (x, y) lands at (x, 2000 - y); origin at the bottom left.
    let frame = with_class(&s, "table-frame");
    assert_eq!(attr(frame[0], "transform"), "matrix(1 0 0 -1 0 2000)");
    assert_eq!(svg::to_svg(2000.0, (0.0, 0.0)), (0.0, 2000.0));
    assert_eq!(svg::to_svg(2000.0, (2000.0, 700.0)), (2000.0, 1300.0));
    // The footprint's reach is the table inset by the radius.
    let reach = with_class(&s, "reach");
    assert_eq!(
        [
            num(reach[0], "x"),
            num(reach[0], "y"),
            num(reach[0], "width"),
            num(reach[0], "height")
        ],
        [150.0, 150.0, 2700.0, 1700.0]
    );
}

#[test]
fn axes_are_labelled_every_500_mm_at_their_place() {
    let s = picture(&[]);
    let ticks = with_class(&s, "tick");
    let on = |axis: &str| -> Vec<&str> {
        ticks
            .iter()
            .copied()
            .filter(|t| attr(t, "data-axis") == axis)
            .collect()
    };
    // 0, 500, …, 3000 along x; 0 … 2000 along y.
    assert_eq!(on("x").len(), 7);
    assert_eq!(on("y").len(), 5);
    let label = |tag: &str| -> String {
        let i = s.find(tag).unwrap() + tag.len() + 1;
        s[i..i + s[i..].find('<').unwrap()].to_string()
    };
    for t in on("x") {
        // Label "1500" sits under x = 1500, below the table (SVG y > 2000).
        assert_eq!(label(t).parse::<f64>().unwrap(), num(t, "x"), "{t}");
        assert!(num(t, "y") > 2000.0);
    }
    for t in on("y") {
        // Label "500" sits left of the table, at the height of table y = 500 (SVG y 1500),
        // its baseline a little lower to centre it on the tick.
        let y: f64 = label(t).parse().unwrap();
        let (_, sy) = svg::to_svg(2000.0, (0.0, y));
        assert!((num(t, "y") - sy - 14.0).abs() < 1e-9, "{t}");
        assert!(num(t, "x") < 0.0);
    }
    assert!(s.contains(">x (mm)</text>") && s.contains(">y (mm)</text>"));
    assert_eq!(with_class(&s, "origin").len(), 1);
}

#[test]
fn traces_waypoints_and_poses_are_drawn() {
    let s = picture(&[]);
    let traces = with_class(&s, "trace");
    assert_eq!(traces.len(), 2);
    // The truth first, wide and solid; the odometry over it, thin and dashed.
    assert_eq!(attr(traces[0], "data-label"), "ground &lt;truth&gt;");
    assert!(!traces[0].contains("stroke-dasharray"));
    assert_eq!(attr(traces[1], "data-label"), "odometry");
    assert!(num(traces[1], "stroke-width") < num(traces[0], "stroke-width"));
    assert!(traces[1].contains("stroke-dasharray"));
    // Points closer than 0.5 mm to the previous drawn one are skipped, the last one is kept;
    // they are table millimetres (the frame maps them).
    assert_eq!(attr(traces[0], "points"), "0.0,0.0 100.0,50.0 100.2,50.0 ");
    // The waypoints, in order, numbered 1, 2, 3 next to them.
    let targets = with_class(&s, "target");
    assert_eq!(targets.len(), 3);
    for (t, &(x, y)) in targets.iter().zip(WAYPOINTS) {
        assert_eq!((num(t, "cx"), num(t, "cy")), (x, y));
    }
    let labels = with_class(&s, "target-label");
    assert_eq!(labels.len(), 3);
    for (i, (t, &(x, y))) in labels.iter().zip(WAYPOINTS).enumerate() {
        let (sx, sy) = svg::to_svg(2000.0, (x, y));
        assert!((num(t, "x") - sx).abs() < 60.0 && (num(t, "y") - sy).abs() < 60.0);
        assert!(s.contains(&format!("{t}>{}</text>", i + 1)));
    }
    // The plan joins the start and the waypoints in order.
    let plan = with_class(&s, "plan");
    assert_eq!(
        attr(plan[0], "points"),
        "1000.0,700.0 2000.0,700.0 2000.0,1700.0 1000.0,1700.0 "
    );
    // Start and end: the footprint, and an arrow along the heading (the end faces +y).
    let poses = with_class(&s, "pose");
    assert_eq!(poses.len(), 2);
    assert_eq!(attr(poses[0], "data-label"), "start");
    assert_eq!(attr(poses[1], "data-label"), "end");
    let end = &s[s.find(poses[1]).unwrap()..];
    let circle = &end[end.find("<circle").unwrap()..];
    assert_eq!(num(circle, "r"), 150.0);
    let line = &end[end.find("<line").unwrap()..];
    assert!((num(line, "x2") - 1000.0).abs() < 0.1 && num(line, "y2") > 700.0 + 100.0);
    // One legend entry per kind: 2 traces, waypoints, start, end, borders, reach.
    assert_eq!(with_class(&s, "legend-entry").len(), 7);
    for text in [
        "ground &lt;truth&gt;",
        "odometry",
        "waypoints, in order",
        "start pose",
        "end pose",
        "table borders (walls)",
    ] {
        assert!(s.contains(&format!(">{text}</text>")), "legend {text}");
    }
}

#[test]
fn obstacles_are_drawn_where_they_are() {
    let none = picture(&[]);
    assert!(with_class(&none, "obstacle").is_empty());
    let s = picture(&[Obstacle {
        label: "rock",
        x_mm: 1200.0,
        y_mm: 0.0,
        width_mm: 600.0,
        height_mm: 300.0,
    }]);
    assert_balanced(&s);
    let o = with_class(&s, "obstacle");
    assert_eq!(o.len(), 1);
    assert_eq!(
        [
            num(o[0], "x"),
            num(o[0], "y"),
            num(o[0], "width"),
            num(o[0], "height")
        ],
        [1200.0, 0.0, 600.0, 300.0]
    );
    assert_eq!(with_class(&s, "legend-entry").len(), 8);
}

#[test]
fn an_empty_run_still_draws_the_table() {
    let s = svg::render(&Picture {
        table_x_mm: 3000.0,
        table_y_mm: 2000.0,
        robot_radius_mm: 0.0,
        obstacles: &[],
        traces: &[],
        waypoints: &[],
        start: None,
        end: None,
    });
    assert_balanced(&s);
    assert_eq!(with_class(&s, "table").len(), 1);
    assert!(with_class(&s, "reach").is_empty());
    assert!(with_class(&s, "plan").is_empty());
    assert_eq!(with_class(&s, "legend-entry").len(), 1);
}
