//! `report.html`: one self-contained page (inline CSS, JS and SVG; nothing from the network)
//! for people: the verdict and each expectation, a zoomable bus timeline, servo positions
//! against their targets, per-node latency histograms and the firmware logs.
//!
//! Figures name their clock: times are run time on the virtual clock (the one clock of the trace,
//! the plant, the emulated and the QEMU boards) in ms; latencies are in µs,
//! on the firmware's own guest clock (its `latency` log lines, as `report.json` has them) or on
//! the wire (question end to answer start, virtual clock).
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use serde::Serialize;

use run_format::clock::{ms, us};

use crate::junit::show_f64;
use crate::run_dir::{
    exchanges, guest_latencies, Exchange, Frame, Latency, OrderArrivals, ServoSample,
};
use crate::summary;
use crate::{Error, RunDir};

const CSS: &str = include_str!("html/report.css");
const JS: &str = include_str!("html/report.js");

mod replay;

/// Renders `run_dir/report.html`'s text from the run directory's files.
pub fn render(run_dir: &Path) -> Result<String, Error> {
    Ok(render_run(&RunDir::load(run_dir)?))
}

/// Writes `run_dir/report.html`; returns its path.
pub fn write(run_dir: &Path) -> Result<PathBuf, Error> {
    let html = render(run_dir)?;
    let path = run_dir.join("report.html");
    std::fs::write(&path, html).map_err(|source| Error::Write {
        path: path.clone(),
        source,
    })?;
    Ok(path)
}

/// HTML-escapes `s` (text and attribute values).
pub fn esc(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&#39;"),
            c => out.push(c),
        }
    }
    out
}

/// A `MoveServos` order as decoded on the bus.
#[derive(Debug, Clone, PartialEq)]
pub struct Order {
    /// Wire start of the order's frame, µs (virtual clock).
    pub t_us: f64,
    /// Move time, ms.
    pub time_ms: f64,
    /// `(servo id, destination)` per servo.
    pub moves: Vec<(u8, u16)>,
    /// Arrival after the order, ms, per servo of `moves` (from `report.json`).
    pub arrived_ms: Vec<Option<f64>>,
}

/// A `MoveServos` frame's move time (ms) and `(servo id, destination)` per servo, decoded from
/// the frame's bytes by the protocol crate; `None` for any other frame.
pub fn move_servos(frame: &Frame) -> Option<(f64, Vec<(u8, u16)>)> {
    let decoded = bus_protocol::Frame::decode(&frame.bytes).ok()?;
    match decoded.message {
        bus_protocol::Message::MoveServos(m) => Some((
            f64::from(m.time_ms),
            m.servos
                .iter()
                .map(|s| (s.id.raw(), s.destination))
                .collect(),
        )),
        _ => None,
    }
}

/// The orders of the run, with the report's arrivals matched to them (an arrivals group
/// goes to the first order not yet matched that moves the same servos to the same places).
pub fn orders(frames: &[Frame], arrivals: &[OrderArrivals]) -> Vec<Order> {
    let mut orders: Vec<Order> = frames
        .iter()
        .filter(|f| !f.error)
        .filter_map(|f| {
            let (time_ms, moves) = move_servos(f)?;
            Some(Order {
                t_us: us(f.start_ns),
                time_ms,
                arrived_ms: vec![None; moves.len()],
                moves,
            })
        })
        .collect();
    let mut used = vec![false; orders.len()];
    for group in arrivals {
        let same = |o: &Order| {
            group.servos.len() == o.moves.len()
                && group
                    .servos
                    .iter()
                    .all(|a| o.moves.contains(&(a.id, a.destination)))
        };
        if let Some(k) = (0..orders.len()).find(|&k| !used[k] && same(&orders[k])) {
            used[k] = true;
            let o = &mut orders[k];
            for a in &group.servos {
                if let Some(j) = o.moves.iter().position(|m| *m == (a.id, a.destination)) {
                    o.arrived_ms[j] = a.after_ns.map(ms);
                }
            }
        }
    }
    orders
}

/// What the page's script draws: the timeline's lanes, frames and latency marks.
#[derive(Debug, Serialize)]
struct TimelineData {
    /// `[wire, node]` per lane.
    lanes: Vec<(String, String)>,
    /// `[lane, start µs, end µs, error 0/1, text]`.
    frames: Vec<(usize, f64, f64, u8, String)>,
    /// `[lane, question end µs, answer start µs]`.
    marks: Vec<(usize, f64, f64)>,
    /// `[label, start µs, end µs]`: places to jump to (orders, decode errors).
    marks_of_interest: Vec<(String, f64, f64)>,
    /// Full range, µs.
    t0: f64,
    t1: f64,
    /// The scenario's time zero (end of discovery), µs, if known.
    zero_us: Option<f64>,
    /// The clock of every time on the page (`virtual clock`, `host clock`).
    clock: String,
}

/// A burst of raw bytes: start µs, end µs, the line bytes.
type Burst = (f64, f64, Vec<u8>);

/// Timeline entries: decoded frames where the wire has them, else bursts of raw bytes
/// (AX-12 bus, I/O link): bytes of one node less than two characters apart.
fn timeline(run: &RunDir, exchanges: &[Exchange]) -> TimelineData {
    let frames = run.frames.as_deref().unwrap_or(&[]);
    let trace = run.trace.as_deref().unwrap_or(&[]);
    let mut lanes: Vec<(String, String)> = Vec::new();
    let mut lane = |wire: &str, node: &str| -> usize {
        match lanes.iter().position(|(w, n)| w == wire && n == node) {
            Some(k) => k,
            None => {
                lanes.push((wire.to_string(), node.to_string()));
                lanes.len() - 1
            }
        }
    };
    let mut out = Vec::new();
    // The wires with decoded frames (a set: a long run has many frames and many bytes).
    let framed: std::collections::BTreeSet<&str> = frames.iter().map(|f| f.wire.as_str()).collect();
    for f in frames {
        let text = match (f.src, f.dst) {
            (Some(s), Some(d)) if !f.error => format!("{s:#04x}→{d:#04x} {}", f.text),
            _ => f.text.clone(),
        };
        out.push((
            lane(&f.wire, &f.node),
            us(f.start_ns),
            us(f.end_ns),
            u8::from(f.error),
            text,
        ));
    }
    // Bursts of the wires without decoded frames.
    let mut bursts: BTreeMap<(String, String), Vec<Burst>> = BTreeMap::new();
    for b in trace.iter().filter(|b| !framed.contains(&b.wire.as_str())) {
        let list = bursts.entry((b.wire.clone(), b.node.clone())).or_default();
        let char_us = (us(b.end_ns) - us(b.start_ns)).max(0.0);
        match list.last_mut() {
            Some(last) if us(b.start_ns) - last.1 < 2.0 * char_us => {
                last.1 = us(b.end_ns);
                last.2.push(b.line);
            }
            _ => list.push((us(b.start_ns), us(b.end_ns), vec![b.line])),
        }
    }
    let mut burst_rows: Vec<(String, String, f64, f64, Vec<u8>)> = bursts
        .into_iter()
        .flat_map(|((w, n), l)| {
            l.into_iter()
                .map(move |(s, e, b)| (w.clone(), n.clone(), s, e, b))
        })
        .collect();
    burst_rows.sort_by(|a, b| a.0.cmp(&b.0).then(a.2.total_cmp(&b.2)));
    for (wire, node, s, e, bytes) in burst_rows {
        let hex: Vec<String> = bytes.iter().take(32).map(|b| format!("{b:02X}")).collect();
        let more = if bytes.len() > 32 { " …" } else { "" };
        let text = format!("{} bytes: {}{more}", bytes.len(), hex.join(" "));
        out.push((lane(&wire, &node), s, e, 0, text));
    }
    let marks: Vec<(usize, f64, f64)> = exchanges
        .iter()
        .map(|x| (lane(&x.wire, &x.node), us(x.q_end_ns), us(x.a_start_ns)))
        .collect();
    // Lanes: the bus first, then the other wires; within a wire, first appearance.
    let mut order: Vec<usize> = (0..lanes.len()).collect();
    order.sort_by_key(|&k| {
        (
            lanes[k].0 != crate::run_dir::BUS_WIRE,
            lanes[k].0.clone(),
            k,
        )
    });
    let remap: Vec<usize> = {
        let mut r = vec![0; lanes.len()];
        for (new, &old) in order.iter().enumerate() {
            r[old] = new;
        }
        r
    };
    let lanes_sorted = order.iter().map(|&k| lanes[k].clone()).collect();
    let frames_out: Vec<(usize, f64, f64, u8, String)> = out
        .into_iter()
        .map(|(l, s, e, x, t)| (remap[l], s, e, x, t))
        .collect();
    let marks: Vec<(usize, f64, f64)> = marks
        .into_iter()
        .map(|(l, q, a)| (remap[l], q, a))
        .collect();
    let mut interest = Vec::new();
    for f in frames
        .iter()
        .filter(|f| f.text.contains("MoveServos ") && !f.error)
    {
        interest.push((
            format!("order at {} ms", show_f64(us(f.start_ns) / 1e3)),
            us(f.start_ns),
            us(f.end_ns),
        ));
    }
    for f in frames.iter().filter(|f| f.error).take(50) {
        interest.push((
            format!("decode error at {} ms", show_f64(us(f.start_ns) / 1e3)),
            us(f.start_ns),
            us(f.end_ns),
        ));
    }
    interest.sort_by(|a, b| a.1.total_cmp(&b.1));
    let (mut t0, mut t1) = (f64::INFINITY, f64::NEG_INFINITY);
    for f in &frames_out {
        t0 = t0.min(f.1);
        t1 = t1.max(f.2);
    }
    if !t0.is_finite() {
        (t0, t1) = (0.0, 1_000.0);
    }
    let pad = ((t1 - t0) * 0.01).max(5.0);
    TimelineData {
        lanes: lanes_sorted,
        frames: frames_out,
        marks,
        marks_of_interest: interest,
        t0: (t0 - pad).max(0.0),
        t1: t1 + pad,
        zero_us: run.report.bus.discovery_ns.map(us),
        clock: summary::clock_word(&run.report),
    }
}

/// The page for `run`.
pub fn render_run(run: &RunDir) -> String {
    let r = &run.report;
    let frames = run.frames.as_deref().unwrap_or(&[]);
    let exchanges = exchanges(frames);
    let verdict = if r.interrupted {
        "interrupted"
    } else if r.passed {
        "passed"
    } else {
        "failed"
    };
    let failed = r.assertions.iter().filter(|a| !a.passed).count();
    let mut h = String::with_capacity(64 * 1024);
    let _ = write!(
        h,
        "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n\
         <meta name=\"viewport\" content=\"width=device-width, initial-scale=1\">\n\
         <title>{} — {} — rig report</title>\n<style>\n{CSS}</style>\n\
         <script>window.__reportErrors=[];window.addEventListener('error',function(e){{window.__reportErrors.push(String(e.message));document.documentElement.setAttribute('data-report-errors',window.__reportErrors.join(' | '));}});</script>\n\
         </head>\n<body>\n",
        esc(&r.scenario),
        verdict.to_uppercase()
    );

    // Header: verdict and figures.
    let _ = write!(
        h,
        "<header class=\"top {verdict}\">\n<div class=\"title\"><span class=\"verdict\" id=\"verdict\">{}</span>\
         <h1>{}</h1></div>\n<div class=\"cards\">\n",
        verdict.to_uppercase(),
        esc(&r.scenario)
    );
    let span_ms = run
        .trace
        .as_deref()
        .and_then(|t| t.iter().map(|b| b.end_ns).max())
        .map(ms);
    let b = &r.bus;
    let cards: Vec<(String, String, bool)> = vec![
        (
            "expectations".into(),
            format!(
                "{} / {} held",
                r.assertions.len() - failed,
                r.assertions.len()
            ),
            failed > 0,
        ),
        ("frames".into(), b.frames.to_string(), false),
        ("polls".into(), b.polls.to_string(), false),
        (
            "answer timeouts".into(),
            b.timeouts.to_string(),
            b.timeouts > 0,
        ),
        (
            "decode errors".into(),
            b.decode_errors.to_string(),
            b.decode_errors > 0,
        ),
        (
            "collisions".into(),
            b.collisions.to_string(),
            b.collisions > 0,
        ),
        (
            "run length".into(),
            span_ms.map_or("–".into(), |ms| format!("{} ms", show_f64(ms.round()))),
            false,
        ),
    ];
    for (label, value, bad) in cards {
        let _ = writeln!(
            h,
            "<div class=\"card{}\"><div class=\"value\">{}</div><div class=\"label\">{}</div></div>",
            if bad { " bad" } else { "" },
            esc(&value),
            esc(&label)
        );
    }
    h.push_str("</div>\n");
    if !b.absent.is_empty() {
        let _ = writeln!(
            h,
            "<p class=\"warn\">Boards absent (never answered the bus master): {}</p>",
            esc(&format!("{:?}", b.absent))
        );
    }
    if r.interrupted {
        h.push_str(
            "<p class=\"warn\">The run was interrupted: its figures cover only what ran.</p>\n",
        );
    }
    let clock = summary::clock_word(r);
    let times = if r.clock.clock() == run_format::Clock::Host {
        "host time (the rig's clock for the lines, the plant and the trace; each board keeps its own)"
    } else {
        "virtual time (the one clock of the boards, the lines, the plant and the trace)"
    };
    let _ = write!(
        h,
        "<p class=\"clocks\">Times: {times}, ms. \
         Latencies: µs, on the firmware's own <b>guest</b> clock or on the <b>wire</b> \
         (question end to answer start, {clock}).</p>\n</header>\n",
    );
    let match_link = if r.r#match.is_some() {
        "<a href=\"#match\">Match</a>"
    } else {
        ""
    };
    let _ = write!(
        h,
        "<nav><a href=\"#summary\">Summary</a><a href=\"#expectations\">Expectations</a>{match_link}<a href=\"#timeline\">Bus timeline</a>\
         <a href=\"#servos\">Servos</a><a href=\"#latency\">Latency</a><a href=\"#logs\">Logs</a></nav>\n<main>\n",
    );

    summary_section(&mut h, run);
    expectations_section(&mut h, run);
    replay::section(&mut h, r.r#match.as_ref());
    timeline_section(&mut h, &clock);
    let orders = orders(frames, &r.arrivals);
    servos_section(&mut h, run, &orders);
    latency_section(&mut h, run, &exchanges);
    logs_section(&mut h, run);

    let _ = write!(
        h,
        "</main>\n<footer>rig-reports {} · from <code>{}</code> · rebuild with <code>rig report DIR</code></footer>\n",
        env!("CARGO_PKG_VERSION"),
        esc(&run.dir.display().to_string())
    );
    let data = timeline(run, &exchanges);
    let json = serde_json::to_string(&data)
        .expect("timeline data serialises")
        .replace("</", "<\\/");
    let _ = write!(
        h,
        "<script type=\"application/json\" id=\"run-data\">{json}</script>\n<script>\n{JS}</script>\n</body>\n</html>\n"
    );
    h
}

fn expectations_section(h: &mut String, run: &RunDir) {
    let r = &run.report;
    h.push_str("<section id=\"expectations\">\n<h2>Expectations</h2>\n");
    if r.assertions.is_empty() {
        h.push_str("<p class=\"empty\">The scenario checks no expectation.</p>\n</section>\n");
        return;
    }
    h.push_str(
        "<table class=\"assertions\">\n<thead><tr><th></th><th>expectation</th><th>measured</th><th>limit</th></tr></thead>\n<tbody>\n",
    );
    for a in &r.assertions {
        let (class, mark) = if a.passed {
            ("pass", "✔ held")
        } else {
            ("fail", "✘ failed")
        };
        let _ = writeln!(
            h,
            "<tr class=\"assertion {class}\"><td class=\"status\"><span class=\"pill {class}\">{mark}</span></td>\
             <td>{}</td><td class=\"num\">{}</td><td class=\"num\">{}</td></tr>",
            esc(&a.name),
            esc(&summary::measured_text(a)),
            esc(&summary::limit_text(a))
        );
    }
    h.push_str("</tbody>\n</table>\n</section>\n");
}

/// The sentences `rig run` prints (see [`summary`]), but for the expectations, which the
/// table below shows with the same names and figures.
fn summary_section(h: &mut String, run: &RunDir) {
    let s = summary::summarise(&run.report);
    let _ = writeln!(
        h,
        "<section id=\"summary\">\n<h2>Summary</h2>\n<p class=\"headline\">{}</p>",
        esc(&s.headline)
    );
    for section in s
        .sections
        .iter()
        .filter(|s| s.title != summary::EXPECTATIONS)
    {
        let class = if section.title == summary::WARNINGS || section.title == summary::FAULTS {
            " class=\"warn\""
        } else {
            ""
        };
        let _ = writeln!(
            h,
            "<h3{class}>{}</h3>\n<ul class=\"summary\">",
            esc(&section.title)
        );
        for line in &section.lines {
            let _ = writeln!(h, "<li>{}</li>", esc(line));
        }
        h.push_str("</ul>\n");
    }
    h.push_str("</section>\n");
}

fn timeline_section(h: &mut String, clock: &str) {
    let _ = write!(
        h,
        "<section id=\"timeline\">\n<h2>Bus timeline</h2>\n\
         <div class=\"toolbar\"><button type=\"button\" id=\"tl-fit\">Fit</button>\
         <button type=\"button\" id=\"tl-in\">Zoom in</button><button type=\"button\" id=\"tl-out\">Zoom out</button>\
         <select id=\"tl-jump\"><option value=\"\">Go to…</option></select>\
         <span id=\"tl-range\" class=\"range\"></span>\
         <span class=\"hint\">wheel: zoom · drag: pan · hover: decoded text · link: #t=FROM,TO (ms)</span></div>\n\
         <div id=\"tl-overview\" class=\"overview\"><div id=\"tl-window\"></div></div>\n\
         <div class=\"timeline-box\"><svg id=\"timeline-svg\" xmlns=\"http://www.w3.org/2000/svg\" role=\"img\" aria-label=\"bus timeline\"></svg>\
         <div id=\"tl-tip\" class=\"tip\" hidden></div></div>\n\
         <p class=\"legend\"><span class=\"sw frame\"></span> frame (colour per node) \
         <span class=\"sw error\"></span> decode error <span class=\"sw mark\"></span> answer latency (wire, {clock})</p>\n\
         <noscript><p class=\"empty\">The timeline needs JavaScript.</p></noscript>\n</section>\n",
    );
}

/// A linear scale from `[d0, d1]` to `[r0, r1]`.
#[derive(Clone, Copy)]
struct Scale {
    d0: f64,
    d1: f64,
    r0: f64,
    r1: f64,
}

impl Scale {
    fn at(&self, v: f64) -> f64 {
        let span = if self.d1 == self.d0 {
            1.0
        } else {
            self.d1 - self.d0
        };
        self.r0 + (v - self.d0) / span * (self.r1 - self.r0)
    }
}

/// About `n` round tick values covering `[lo, hi]`.
fn ticks(lo: f64, hi: f64, n: usize) -> Vec<f64> {
    if hi <= lo || n == 0 {
        return vec![lo];
    }
    let raw = (hi - lo) / n as f64;
    let mag = 10f64.powf(raw.log10().floor());
    let step = [1.0, 2.0, 5.0, 10.0]
        .iter()
        .map(|m| m * mag)
        .find(|s| *s >= raw)
        .unwrap_or(10.0 * mag);
    let mut t = (lo / step).ceil() * step;
    let mut out = Vec::new();
    while t <= hi + step * 1e-9 {
        out.push(t);
        t += step;
    }
    out
}

const PLOT_W: f64 = 560.0;
const PLOT_H: f64 = 190.0;
const M_LEFT: f64 = 58.0;
const M_RIGHT: f64 = 12.0;
const M_TOP: f64 = 12.0;
const M_BOTTOM: f64 = 30.0;

/// Axes, grid and tick labels of a plot.
fn axes(h: &mut String, x: Scale, y: Scale, x_label: &str, y_label: &str) {
    for t in ticks(y.d0, y.d1, 4) {
        let py = y.at(t);
        let _ = write!(
            h,
            "<line class=\"grid\" x1=\"{:.1}\" x2=\"{:.1}\" y1=\"{py:.1}\" y2=\"{py:.1}\"/>\
             <text class=\"tick\" x=\"{:.1}\" y=\"{:.1}\" text-anchor=\"end\">{}</text>",
            x.r0,
            x.r1,
            x.r0 - 5.0,
            py + 3.5,
            show_f64(t)
        );
    }
    for t in ticks(x.d0, x.d1, 6) {
        let px = x.at(t);
        let _ = write!(
            h,
            "<line class=\"grid\" x1=\"{px:.1}\" x2=\"{px:.1}\" y1=\"{:.1}\" y2=\"{:.1}\"/>\
             <text class=\"tick\" x=\"{px:.1}\" y=\"{:.1}\" text-anchor=\"middle\">{}</text>",
            y.r1,
            y.r0,
            y.r0 + 14.0,
            show_f64(t)
        );
    }
    let _ = write!(
        h,
        "<line class=\"axis\" x1=\"{0:.1}\" x2=\"{1:.1}\" y1=\"{2:.1}\" y2=\"{2:.1}\"/>\
         <text class=\"axis-label\" x=\"{1:.1}\" y=\"{3:.1}\" text-anchor=\"end\">{4}</text>\
         <text class=\"axis-label\" x=\"10\" y=\"{5:.1}\" transform=\"rotate(-90 10 {5:.1})\" text-anchor=\"middle\">{6}</text>",
        x.r0,
        x.r1,
        y.r0,
        y.r0 + 27.0,
        esc(x_label),
        (y.r0 + y.r1) / 2.0,
        esc(y_label)
    );
}

fn servos_section(h: &mut String, run: &RunDir, orders: &[Order]) {
    let clock = summary::clock_word(&run.report);
    h.push_str("<section id=\"servos\">\n<h2>Servos</h2>\n");
    let Some(samples) = run.servos.as_deref().filter(|s| !s.is_empty()) else {
        h.push_str("<p class=\"empty\">No servo positions were recorded (<code>servos.csv</code>).</p>\n</section>\n");
        return;
    };
    let _ = write!(
        h,
        "<p class=\"legend\"><span class=\"sw pos\"></span> position ({clock}) \
         <span class=\"sw target\"></span> target of an order <span class=\"sw due\"></span> due (order + move time) \
         <span class=\"sw arrived\"></span> arrived (report)</p>\n<div class=\"plots\">\n",
    );
    let mut by_id: BTreeMap<u8, Vec<ServoSample>> = BTreeMap::new();
    for s in samples {
        by_id.entry(s.id).or_default().push(*s);
    }
    let t_end_us = samples
        .iter()
        .map(|s| s.t_us as f64)
        .chain(run.trace.iter().flatten().map(|b| us(b.end_ns)))
        .chain(orders.iter().map(|o| o.t_us + o.time_ms * 1e3 * 1.2))
        .fold(0.0, f64::max);
    let x_max_ms = (t_end_us / 1e3).max(1.0);
    let x = Scale {
        d0: 0.0,
        d1: x_max_ms,
        r0: M_LEFT,
        r1: PLOT_W - M_RIGHT,
    };
    let report_targets: Vec<(u8, u16)> = run
        .report
        .arrivals
        .iter()
        .flat_map(|o| o.servos.iter().map(|a| (a.id, a.destination)))
        .collect();
    for (id, mut list) in by_id {
        list.sort_by_key(|s| s.t_us);
        let mine: Vec<(&Order, usize)> = orders
            .iter()
            .filter_map(|o| o.moves.iter().position(|m| m.0 == id).map(|j| (o, j)))
            .collect();
        let mut lo = list
            .iter()
            .map(|s| f64::from(s.position))
            .fold(f64::INFINITY, f64::min);
        let mut hi = list
            .iter()
            .map(|s| f64::from(s.position))
            .fold(f64::NEG_INFINITY, f64::max);
        for (o, j) in &mine {
            lo = lo.min(f64::from(o.moves[*j].1));
            hi = hi.max(f64::from(o.moves[*j].1));
        }
        let loose: Vec<u16> = if mine.is_empty() {
            report_targets
                .iter()
                .filter(|t| t.0 == id)
                .map(|t| t.1)
                .collect()
        } else {
            Vec::new()
        };
        for d in &loose {
            lo = lo.min(f64::from(*d));
            hi = hi.max(f64::from(*d));
        }
        let pad = ((hi - lo) * 0.08).max(5.0);
        let y = Scale {
            d0: lo - pad,
            d1: hi + pad,
            r0: PLOT_H - M_BOTTOM,
            r1: M_TOP,
        };
        let moved = list.iter().any(|s| s.position != list[0].position);
        let _ = write!(
            h,
            "<figure class=\"plot servo\" id=\"servo-{id}\"><figcaption>servo {id} <span class=\"sub\">board {}, local {} · {}</span></figcaption>\n\
             <svg viewBox=\"0 0 {PLOT_W} {PLOT_H}\" xmlns=\"http://www.w3.org/2000/svg\" role=\"img\" aria-label=\"servo {id} position\">",
            id / 10,
            id % 10,
            if moved { "moved" } else { "still" }
        );
        axes(h, x, y, &format!("ms ({clock})"), "position");
        // Targets: from each order to the next order moving this servo.
        for (k, (o, j)) in mine.iter().enumerate() {
            let dest = f64::from(o.moves[*j].1);
            let until = mine.get(k + 1).map_or(x_max_ms, |(n, _)| n.t_us / 1e3);
            let (x0, x1, py) = (x.at(o.t_us / 1e3), x.at(until), y.at(dest));
            let due = x.at((o.t_us / 1e3) + o.time_ms);
            let _ = write!(
                h,
                "<line class=\"target\" x1=\"{x0:.1}\" x2=\"{x1:.1}\" y1=\"{py:.1}\" y2=\"{py:.1}\"><title>target {} from the order at {} ms</title></line>\
                 <line class=\"due\" x1=\"{due:.1}\" x2=\"{due:.1}\" y1=\"{:.1}\" y2=\"{:.1}\"><title>due {} ms after the order ({} ms)</title></line>",
                o.moves[*j].1,
                show_f64(o.t_us / 1e3),
                y.r0,
                y.r1,
                show_f64(o.time_ms),
                show_f64(o.t_us / 1e3 + o.time_ms)
            );
            if let Some(after) = o.arrived_ms[*j] {
                let ax = x.at(o.t_us / 1e3 + after);
                let _ = write!(
                    h,
                    "<circle class=\"arrived\" cx=\"{ax:.1}\" cy=\"{py:.1}\" r=\"4.5\"><title>arrived {} ms after the order</title></circle>",
                    show_f64(after)
                );
            }
        }
        for d in loose {
            let py = y.at(f64::from(d));
            let _ = write!(
                h,
                "<line class=\"target\" x1=\"{:.1}\" x2=\"{:.1}\" y1=\"{py:.1}\" y2=\"{py:.1}\"><title>target {d}</title></line>",
                x.r0, x.r1
            );
        }
        // The position, a step line (recorded on change).
        let mut pts = String::new();
        let mut last: Option<f64> = None;
        for s in &list {
            let (px, py) = (x.at(s.t_us as f64 / 1e3), y.at(f64::from(s.position)));
            if let Some(ly) = last {
                let _ = write!(pts, "{px:.1},{ly:.1} ");
            }
            let _ = write!(pts, "{px:.1},{py:.1} ");
            last = Some(py);
        }
        if let Some(ly) = last {
            let _ = write!(pts, "{:.1},{ly:.1}", x.r1);
        }
        let first = list[0];
        let final_ = list[list.len() - 1];
        let _ = writeln!(
            h,
            "<polyline class=\"pos\" points=\"{pts}\"><title>servo {id}: {} → {} ({} samples)</title></polyline></svg></figure>",
            first.position,
            final_.position,
            list.len()
        );
    }
    h.push_str("</div>\n</section>\n");
}

/// A histogram of `samples` (µs), with an optional budget line.
fn histogram(h: &mut String, title: &str, class: &str, samples: &[f64], budget: Option<f64>) {
    let _ = write!(
        h,
        "<figure class=\"plot hist {class}\"><figcaption>{}</figcaption>",
        esc(title)
    );
    if samples.is_empty() {
        h.push_str("<p class=\"empty\">no samples</p></figure>\n");
        return;
    }
    let mut lo = samples.iter().copied().fold(f64::INFINITY, f64::min);
    let mut hi = samples.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    if let Some(b) = budget {
        // Show the budget when it is near the samples (else the bars would be one pixel).
        if b <= hi * 3.0 {
            hi = hi.max(b);
        }
    }
    if hi - lo < 1.0 {
        lo -= 0.5;
        hi += 0.5;
    }
    let bins = 24usize;
    let width = (hi - lo) / bins as f64;
    let mut counts = vec![0usize; bins];
    for &s in samples {
        let k = (((s - lo) / width) as usize).min(bins - 1);
        counts[k] += 1;
    }
    let top = *counts.iter().max().unwrap_or(&1) as f64;
    let x = Scale {
        d0: lo,
        d1: hi,
        r0: M_LEFT,
        r1: PLOT_W - M_RIGHT,
    };
    let y = Scale {
        d0: 0.0,
        d1: top * 1.1,
        r0: PLOT_H - M_BOTTOM,
        r1: M_TOP,
    };
    let _ = write!(
        h,
        "<svg viewBox=\"0 0 {PLOT_W} {PLOT_H}\" xmlns=\"http://www.w3.org/2000/svg\" role=\"img\" aria-label=\"{}\">",
        esc(title)
    );
    axes(h, x, y, "µs", "answers");
    for (k, &c) in counts.iter().enumerate() {
        if c == 0 {
            continue;
        }
        let (b0, b1) = (lo + k as f64 * width, lo + (k + 1) as f64 * width);
        let (x0, x1) = (x.at(b0), x.at(b1));
        let (y0, y1) = (y.at(c as f64), y.at(0.0));
        let _ = write!(
            h,
            "<rect class=\"bar\" x=\"{:.1}\" y=\"{y0:.1}\" width=\"{:.1}\" height=\"{:.1}\"><title>{c} answers in {}–{} µs</title></rect>",
            x0 + 0.5,
            (x1 - x0 - 1.0).max(1.0),
            y1 - y0,
            show_f64(b0),
            show_f64(b1)
        );
    }
    if let Some(b) = budget.filter(|b| *b <= hi) {
        let bx = x.at(b);
        let _ = write!(
            h,
            "<line class=\"budget\" x1=\"{bx:.1}\" x2=\"{bx:.1}\" y1=\"{:.1}\" y2=\"{:.1}\"><title>budget {} µs</title></line>\
             <text class=\"budget-label\" x=\"{:.1}\" y=\"{:.1}\" text-anchor=\"end\">budget {} µs</text>",
            y.r0,
            y.r1,
            show_f64(b),
            bx - 4.0,
            y.r1 + 10.0,
            show_f64(b)
        );
    }
    h.push_str("</svg></figure>\n");
}

fn latency_section(h: &mut String, run: &RunDir, exchanges: &[Exchange]) {
    let r = &run.report;
    let clock = summary::clock_word(r);
    h.push_str("<section id=\"latency\">\n<h2>Answer latency</h2>\n");
    let mut nodes: Vec<String> = r.latency.keys().cloned().collect();
    for x in exchanges {
        if !nodes.contains(&x.node) {
            nodes.push(x.node.clone());
        }
    }
    for (node, log) in &run.log_entries {
        if !nodes.contains(node) && !guest_latencies(log).is_empty() {
            nodes.push(node.clone());
        }
    }
    if nodes.is_empty() {
        h.push_str("<p class=\"empty\">No node answered a question.</p>\n</section>\n");
        return;
    }
    h.push_str(
        "<table class=\"latency\">\n<thead><tr><th>node</th><th>measured</th><th>answers</th><th>min µs</th>\
         <th>median µs</th><th>p99 µs</th><th>max µs</th></tr></thead>\n<tbody>\n",
    );
    let row = |h: &mut String, class: &str, node: &str, what: &str, l: &Latency| {
        let _ = writeln!(
            h,
            "<tr class=\"{class}\"><td>{}</td><td>{}</td><td class=\"num\">{}</td><td class=\"num\">{}</td>\
             <td class=\"num\">{}</td><td class=\"num\">{}</td><td class=\"num\">{}</td></tr>",
            esc(node),
            esc(what),
            l.count,
            show_f64(us(l.min_ns)),
            show_f64(us(l.median_ns)),
            show_f64(us(l.p99_ns)),
            show_f64(us(l.max_ns))
        );
    };
    let mut per_node = Vec::new();
    for node in &nodes {
        let own = run
            .log_entries
            .get(node)
            .map(|l| guest_latencies(l))
            .unwrap_or_default();
        let wire: Vec<u64> = exchanges
            .iter()
            .filter(|x| &x.node == node)
            .map(|x| x.a_start_ns - x.q_end_ns)
            .collect();
        // The runner's figures when it gave them, else the same figures from the files.
        let of = |clock, samples: &[u64]| Latency::of(clock, samples.to_vec());
        if let Some(l) = r
            .latency
            .get(node)
            .copied()
            .or_else(|| of(r.clock.clock(), &wire))
        {
            row(h, "wire", node, &summary::wire_latency(&clock), &l);
        }
        if let Some(l) = r
            .firmware_latency
            .get(node)
            .copied()
            .or_else(|| of(run_format::Clock::Guest, &own))
        {
            row(h, "own", node, summary::OWN_LATENCY, &l);
        }
        let in_us = |v: Vec<u64>| -> Vec<f64> { v.into_iter().map(us).collect() };
        per_node.push((node.clone(), in_us(own), in_us(wire)));
    }
    h.push_str("</tbody>\n</table>\n<div class=\"plots\">\n");
    for (node, own, wire) in per_node {
        // The budget of a latency expectation on this node, if any: it holds the wire figure.
        let budget = r
            .assertions
            .iter()
            .find(|a| a.name.starts_with(&format!("{node}: answer latency")))
            .and_then(|a| a.limit.as_f64());
        if !wire.is_empty() {
            histogram(
                h,
                &format!(
                    "{node}: {} answers {}",
                    wire.len(),
                    summary::wire_latency(&clock)
                ),
                "wire",
                &wire,
                budget,
            );
        }
        if !own.is_empty() {
            histogram(
                h,
                &format!("{node}: {} answers {}", own.len(), summary::OWN_LATENCY),
                "guest",
                &own,
                None,
            );
        }
    }
    h.push_str("</div>\n</section>\n");
}

fn logs_section(h: &mut String, run: &RunDir) {
    const MAX_LINES: usize = 20_000;
    h.push_str("<section id=\"logs\">\n<h2>Firmware logs</h2>\n");
    if run.logs.is_empty() {
        h.push_str("<p class=\"empty\">No firmware logs (<code>logs/</code>).</p>\n</section>\n");
        return;
    }
    h.push_str("<div class=\"toolbar\"><input type=\"search\" id=\"log-filter\" placeholder=\"filter log lines\"></div>\n");
    for (node, lines) in &run.logs {
        let warn = lines.iter().filter(|l| level_of(l) == Some("warn")).count();
        let err = lines
            .iter()
            .filter(|l| level_of(l) == Some("error"))
            .count();
        let _ = write!(
            h,
            "<details class=\"log\" open><summary>{} <span class=\"sub\">{} lines{}{}</span></summary><pre>",
            esc(node),
            lines.len(),
            if warn > 0 { format!(", {warn} warnings") } else { String::new() },
            if err > 0 { format!(", {err} errors") } else { String::new() },
        );
        for l in lines.iter().take(MAX_LINES) {
            let class = level_of(l).unwrap_or("none");
            let _ = write!(h, "<span class=\"ln lv-{class}\">{}</span>", esc(l));
        }
        if lines.len() > MAX_LINES {
            let _ = write!(
                h,
                "<span class=\"ln more\">… {} more lines in logs/{}.log</span>",
                lines.len() - MAX_LINES,
                esc(node)
            );
        }
        h.push_str("</pre></details>\n");
    }
    h.push_str("</section>\n");
}

/// The level word of a decoded defmt log line (`   1.000123 INFO  boot`), lower case.
fn level_of(line: &str) -> Option<&'static str> {
    let mut words = line.split_whitespace();
    words.next()?;
    match words.next()? {
        "TRACE" => Some("trace"),
        "DEBUG" => Some("debug"),
        "INFO" => Some("info"),
        "WARN" => Some("warn"),
        "ERROR" => Some("error"),
        _ => None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_move_servos_frame_is_decoded_from_its_bytes() {
        use bus_protocol::{instructions::MoveServos, Address};
        let order = MoveServos::new(1000, &[(12, 12546, 0), (17, 512, 200), (38, 125, 300)]);
        let bytes = bus_protocol::Frame::new(Address::IA, Address::BROADCAST, order.unwrap())
            .to_bytes()
            .unwrap()
            .to_vec();
        let frame = |bytes: Vec<u8>| Frame {
            wire: "bus".into(),
            node: "ia".into(),
            start_ns: 0,
            end_ns: 1,
            src: Some(0),
            dst: Some(0xFF),
            // What a person reads; never parsed.
            text: "MoveServos 5ms [x→1 τ0]".into(),
            error: false,
            bytes,
            latency_ns: None,
        };
        assert_eq!(
            move_servos(&frame(bytes.clone())),
            Some((1000.0, vec![(12, 12546), (17, 512), (38, 125)]))
        );
        let mut bad_crc = bytes;
        *bad_crc.last_mut().unwrap() ^= 1;
        assert_eq!(move_servos(&frame(bad_crc)), None);
        assert_eq!(move_servos(&frame(Vec::new())), None);
    }

    #[test]
    fn ticks_are_round() {
        assert_eq!(ticks(0.0, 10.0, 5), vec![0.0, 2.0, 4.0, 6.0, 8.0, 10.0]);
        assert_eq!(ticks(3.0, 3.0, 5), vec![3.0]);
    }

    #[test]
    fn escaping() {
        assert_eq!(
            esc("<a href=\"x\">&'"),
            "&lt;a href=&quot;x&quot;&gt;&amp;&#39;"
        );
    }

    #[test]
    fn log_levels() {
        assert_eq!(level_of("   0.000100 WARN  slow"), Some("warn"));
        assert_eq!(level_of("       qemu something"), None);
    }
}
