//! JUnit XML for CI viewers: one `<testsuite>` per scenario run, one `<testcase>` per checked
//! expectation, a `<failure>` naming the measured value and the limit when it did not hold.
//!
//! An interrupted run gets one more test case, `run completed`, with an `<error>`: the figures
//! of an interrupted run cover only what ran, and CI must not count it green.
use std::path::Path;

use quick_xml::events::{BytesDecl, BytesEnd, BytesStart, BytesText, Event};
use quick_xml::Writer;

use crate::run_dir::{read_report, Report};
use crate::Error;

/// A JSON value of `report.json` as people read it: numbers as they are, `null` as `none`,
/// `[a, b]` as `[a, b]`.
pub fn show_value(v: &serde_json::Value) -> String {
    match v {
        serde_json::Value::Null => "none".to_string(),
        serde_json::Value::String(s) => s.clone(),
        serde_json::Value::Number(n) => match n.as_f64() {
            Some(f) if n.is_f64() => show_f64(f),
            _ => n.to_string(),
        },
        serde_json::Value::Array(a) => {
            let items: Vec<String> = a.iter().map(show_value).collect();
            format!("[{}]", items.join(", "))
        }
        other => other.to_string(),
    }
}

/// `f` with at most 3 decimals and no trailing zeros: `1002.5`, `950`.
pub fn show_f64(f: f64) -> String {
    let s = format!("{f:.3}");
    let s = s.trim_end_matches('0').trim_end_matches('.');
    if s == "-0" {
        "0".to_string()
    } else {
        s.to_string()
    }
}

/// The failure message of an assertion: `measured 1102.4 ms, limit [950, 1050] ms`.
pub fn failure_message(a: &crate::run_dir::Assertion) -> String {
    format!(
        "measured {}, limit {}",
        crate::summary::measured_text(a),
        crate::summary::limit_text(a)
    )
}

/// XML 1.0 cannot hold most control characters, even escaped: drop them.
fn xml_text(s: &str) -> String {
    s.chars()
        .filter(|&c| !c.is_control() || matches!(c, '\t' | '\n' | '\r'))
        .collect()
}

type XmlWriter = Writer<Vec<u8>>;

fn start(w: &mut XmlWriter, name: &str, attrs: &[(&str, &str)]) -> Result<(), Error> {
    let mut e = BytesStart::new(name);
    for (k, v) in attrs {
        e.push_attribute((*k, xml_text(v).as_str()));
    }
    w.write_event(Event::Start(e)).map_err(xml_err)
}

fn empty(w: &mut XmlWriter, name: &str, attrs: &[(&str, &str)]) -> Result<(), Error> {
    let mut e = BytesStart::new(name);
    for (k, v) in attrs {
        e.push_attribute((*k, xml_text(v).as_str()));
    }
    w.write_event(Event::Empty(e)).map_err(xml_err)
}

fn end(w: &mut XmlWriter, name: &str) -> Result<(), Error> {
    w.write_event(Event::End(BytesEnd::new(name)))
        .map_err(xml_err)
}

fn text(w: &mut XmlWriter, s: &str) -> Result<(), Error> {
    w.write_event(Event::Text(BytesText::new(&xml_text(s))))
        .map_err(xml_err)
}

fn xml_err(source: std::io::Error) -> Error {
    Error::Xml { source }
}

/// Counts of a suite: (tests, failures, errors).
fn counts(r: &Report) -> (usize, usize, usize) {
    let failures = r.assertions.iter().filter(|a| !a.passed).count();
    let errors = usize::from(r.interrupted);
    (r.assertions.len() + errors, failures, errors)
}

/// JUnit XML of `reports`, one `<testsuite>` each, in one `<testsuites name="rig">`.
pub fn render(reports: &[Report]) -> Result<String, Error> {
    let mut w = Writer::new_with_indent(Vec::new(), b' ', 2);
    w.write_event(Event::Decl(BytesDecl::new("1.0", Some("UTF-8"), None)))
        .map_err(xml_err)?;
    let (mut tests, mut failures, mut errors) = (0, 0, 0);
    for r in reports {
        let (t, f, e) = counts(r);
        tests += t;
        failures += f;
        errors += e;
    }
    start(
        &mut w,
        "testsuites",
        &[
            ("name", "rig"),
            ("tests", &tests.to_string()),
            ("failures", &failures.to_string()),
            ("errors", &errors.to_string()),
        ],
    )?;
    for r in reports {
        suite(&mut w, r)?;
    }
    end(&mut w, "testsuites")?;
    let mut out = String::from_utf8(w.into_inner()).expect("the writer writes UTF-8");
    out.push('\n');
    Ok(out)
}

fn suite(w: &mut XmlWriter, r: &Report) -> Result<(), Error> {
    let (tests, failures, errors) = counts(r);
    let classname = format!("rig.scenario.{}", r.scenario);
    start(
        w,
        "testsuite",
        &[
            ("name", &r.scenario),
            ("tests", &tests.to_string()),
            ("failures", &failures.to_string()),
            ("errors", &errors.to_string()),
            ("skipped", "0"),
        ],
    )?;
    // Figures CI viewers show beside the cases: the summary's sentences (latency with its
    // clock, bus health, the clock, warnings), as the terminal and report.html say them.
    start(w, "properties", &[])?;
    let summary = crate::summary::summarise(r);
    for section in &summary.sections {
        if section.title == crate::summary::EXPECTATIONS {
            continue;
        }
        for line in &section.lines {
            empty(
                w,
                "property",
                &[("name", &section.title), ("value", &xml_text(line))],
            )?;
        }
    }
    end(w, "properties")?;
    for a in &r.assertions {
        if a.passed {
            empty(
                w,
                "testcase",
                &[("name", &a.name), ("classname", &classname)],
            )?;
            continue;
        }
        start(
            w,
            "testcase",
            &[("name", &a.name), ("classname", &classname)],
        )?;
        let message = failure_message(a);
        start(
            w,
            "failure",
            &[("message", &message), ("type", "expectation")],
        )?;
        text(
            w,
            &format!(
                "{}\nmeasured: {}\nlimit: {}",
                a.name,
                crate::summary::measured_text(a),
                crate::summary::limit_text(a)
            ),
        )?;
        end(w, "failure")?;
        end(w, "testcase")?;
    }
    if r.interrupted {
        start(
            w,
            "testcase",
            &[("name", "run completed"), ("classname", &classname)],
        )?;
        empty(
            w,
            "error",
            &[
                (
                    "message",
                    "the run was interrupted: its figures cover only what ran",
                ),
                ("type", "interrupted"),
            ],
        )?;
        end(w, "testcase")?;
    }
    end(w, "testsuite")
}

/// Writes the JUnit XML of the runs in `run_dirs` (each one's `report.json`) to `file`.
pub fn write<P: AsRef<Path>>(run_dirs: &[P], file: &Path) -> Result<(), Error> {
    let reports = run_dirs
        .iter()
        .map(|d| read_report(d.as_ref()))
        .collect::<Result<Vec<_>, _>>()?;
    let xml = render(&reports)?;
    std::fs::write(file, xml).map_err(|source| Error::Write {
        path: file.to_path_buf(),
        source,
    })
}
