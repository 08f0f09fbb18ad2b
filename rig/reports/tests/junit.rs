//! JUnit XML: well-formed (parsed back), one suite per run, one case per expectation, failures
//! with the measured value and the limit.
mod support;

use quick_xml::events::Event;
use quick_xml::{Reader, XmlVersion};
use rig_reports::junit;
use support::tools::PYTHON;
use support::{seed_dir, SampleRun};

/// (element name, attributes) of every start or empty element, parsing the whole document.
fn elements(xml: &str) -> Vec<(String, Vec<(String, String)>)> {
    let mut reader = Reader::from_str(xml);
    reader.config_mut().check_end_names = true;
    let mut out = Vec::new();
    let mut depth = 0i32;
    loop {
        let event = reader.read_event().expect("well-formed XML");
        match &event {
            Event::Start(e) | Event::Empty(e) => {
                let attrs = e
                    .attributes()
                    .map(|a| {
                        let a = a.expect("well-formed attribute");
                        (
                            a.key.as_ref().to_string(),
                            a.normalized_value(XmlVersion::Implicit1_0)
                                .expect("attribute unescapes")
                                .into_owned(),
                        )
                    })
                    .collect();
                out.push((e.name().as_ref().to_string(), attrs));
                if matches!(event, Event::Start(_)) {
                    depth += 1;
                }
            }
            Event::End(_) => depth -= 1,
            Event::Eof => break,
            _ => {}
        }
    }
    assert_eq!(depth, 0);
    out
}

fn attr<'a>(attrs: &'a [(String, String)], key: &str) -> &'a str {
    attrs
        .iter()
        .find(|(k, _)| k == key)
        .map(|(_, v)| v.as_str())
        .unwrap_or_else(|| panic!("no attribute {key} in {attrs:?}"))
}

#[test]
fn one_suite_per_run_one_case_per_expectation() {
    let (dir, _) = seed_dir();
    let mut other = SampleRun::seed();
    other.report["scenario"] = "second".into();
    other.report["interrupted"] = true.into();
    let dir2 = tempfile::tempdir().unwrap();
    other.write(dir2.path());
    let out = dir.path().join("junit.xml");
    junit::write(&[dir.path(), dir2.path()], &out).unwrap();
    let xml = std::fs::read_to_string(&out).unwrap();
    assert!(
        xml.starts_with("<?xml version=\"1.0\" encoding=\"UTF-8\"?>"),
        "{xml}"
    );

    let els = elements(&xml);
    let suites: Vec<_> = els.iter().filter(|(n, _)| n == "testsuite").collect();
    assert_eq!(suites.len(), 2, "{xml}");
    assert_eq!(attr(&suites[0].1, "name"), "sample-seed");
    assert_eq!(attr(&suites[0].1, "tests"), "7");
    assert_eq!(attr(&suites[0].1, "failures"), "2");
    assert_eq!(attr(&suites[0].1, "errors"), "0");
    // The interrupted run has one more case, in error.
    assert_eq!(attr(&suites[1].1, "name"), "second");
    assert_eq!(attr(&suites[1].1, "tests"), "8");
    assert_eq!(attr(&suites[1].1, "errors"), "1");
    let root = &els[0];
    assert_eq!(root.0, "testsuites");
    assert_eq!(attr(&root.1, "tests"), "15");
    assert_eq!(attr(&root.1, "failures"), "4");

    let cases: Vec<_> = els.iter().filter(|(n, _)| n == "testcase").collect();
    assert_eq!(cases.len(), 15);
    assert_eq!(
        attr(&cases[0].1, "name"),
        "servo 12 reaches 12546 in 5 ms ± 5 %"
    );
    assert_eq!(attr(&cases[0].1, "classname"), "rig.scenario.sample-seed");
    // Escaping round-trips.
    assert_eq!(attr(&cases[6].1, "name"), "servo <x> & \"quotes\"");
    assert!(xml.contains("&lt;x&gt; &amp;"), "{xml}");

    let failures: Vec<_> = els.iter().filter(|(n, _)| n == "failure").collect();
    assert_eq!(failures.len(), 4);
    assert_eq!(
        attr(&failures[0].1, "message"),
        "measured 5.61 ms, limit [4.75, 5.25] ms"
    );
    assert_eq!(attr(&failures[1].1, "message"), "measured 1, limit 0");
    let errors: Vec<_> = els.iter().filter(|(n, _)| n == "error").collect();
    assert_eq!(errors.len(), 1);
    assert!(attr(&errors[0].1, "message").contains("interrupted"));
    // Latency figures name their clock.
    assert!(
        xml.contains("name=\"Answer latency (question end to answer start, µs)\" value=\"mf1 on the wire (virtual clock): 6 answers, min 18.0 / median 19.0 / p99 22.0 / max 22.0 µs\""),
        "{xml}"
    );
}

#[test]
fn failure_text_holds_name_measured_and_limit() {
    let (dir, _) = seed_dir();
    let report = rig_reports::run_dir::read_report(dir.path()).unwrap();
    let xml = junit::render(&[report]).unwrap();
    let mut reader = Reader::from_str(&xml);
    let mut in_failure = false;
    let mut texts = Vec::new();
    loop {
        match reader.read_event().unwrap() {
            Event::Start(e) if e.name().as_ref() == "failure" => in_failure = true,
            Event::End(e) if e.name().as_ref() == "failure" => in_failure = false,
            Event::Text(t) if in_failure => texts.push(t.xml10_content().into_owned()),
            Event::Eof => break,
            _ => {}
        }
    }
    assert_eq!(
        texts[0],
        "servo 17 reaches 512 in 5 ms ± 5 %\nmeasured: 5.61 ms\nlimit: [4.75, 5.25] ms"
    );
}

#[test]
fn control_characters_do_not_break_the_xml() {
    let (dir, mut run) = seed_dir();
    run.report["assertions"][0]["name"] = "bell \u{7} and nul \u{0} ok".into();
    run.write(dir.path());
    let report = rig_reports::run_dir::read_report(dir.path()).unwrap();
    let xml = junit::render(&[report]).unwrap();
    let els = elements(&xml);
    let case = els.iter().find(|(n, _)| n == "testcase").unwrap();
    assert_eq!(attr(&case.1, "name"), "bell  and nul  ok");
}

#[test]
fn values_read_as_people_write_them() {
    use serde_json::json;
    assert_eq!(junit::show_value(&json!(null)), "none");
    assert_eq!(junit::show_value(&json!(950.0)), "950");
    assert_eq!(junit::show_value(&json!(1002.51234)), "1002.512");
    assert_eq!(junit::show_value(&json!([4.75, 5.25])), "[4.75, 5.25]");
    assert_eq!(junit::show_value(&json!(3)), "3");
}

#[test]
#[cfg_attr(
    missing_python3,
    ignore = "python3 is not installed: install the Debian package python3 (scripts/setup does not install it)"
)]
fn another_xml_parser_reads_it_too() {
    // Python's standard XML parser: a parser nobody here wrote.
    let python = support::tool(&PYTHON);
    let (dir, _) = seed_dir();
    let out = dir.path().join("junit.xml");
    junit::write(&[dir.path()], &out).unwrap();
    let check = std::process::Command::new(python)
        .arg("-c")
        .arg(
            "import sys, xml.etree.ElementTree as E\n\
             r = E.parse(sys.argv[1]).getroot()\n\
             s = r.find('testsuite')\n\
             print(r.tag, s.get('name'), len(s.findall('testcase')), len(s.findall('testcase/failure')))",
        )
        .arg(&out)
        .output()
        .unwrap();
    assert!(
        check.status.success(),
        "{}",
        String::from_utf8_lossy(&check.stderr)
    );
    assert_eq!(
        String::from_utf8_lossy(&check.stdout).trim(),
        "testsuites sample-seed 7 2"
    );
}

/// An `ignore` reason has to be a literal: each test's is its tool's failure message.
#[test]
fn ignore_reasons_are_the_tools_messages() {
    for (source, tool, tests) in [
        (include_str!("vcd.rs"), &support::tools::SIGROK, 1),
        (include_str!("html.rs"), &support::tools::CHROMIUM, 5),
        (include_str!("junit.rs"), &PYTHON, 1),
    ] {
        let attr = format!("    {},\n    ignore = {:?}\n)]", tool.cfg, tool.missing);
        assert_eq!(source.matches(&attr).count(), tests, "{attr}");
    }
}
