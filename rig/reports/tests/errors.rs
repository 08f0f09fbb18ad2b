//! Errors name the file and the line, and carry their source; readers tolerate what they do
//! not know.
mod support;

use std::error::Error as _;

use rig_reports::run_dir::{read_frames, read_report, read_servos, RunDir};
use rig_reports::Error;
use support::seed_dir;

#[test]
fn a_frame_without_a_field_is_named_with_its_line() {
    let (dir, _) = seed_dir();
    let path = dir.path().join("frames.jsonl");
    let mut text = std::fs::read_to_string(&path).unwrap();
    text.push_str("{\"wire\":\"bus\",\"node\":\"ia\",\"start_ns\":1000}\n");
    let n = text.lines().count();
    std::fs::write(&path, text).unwrap();
    let e = read_frames(dir.path()).unwrap_err();
    assert_eq!(
        e.to_string(),
        format!("{}:{n}: missing field `end_ns`", path.display())
    );
    assert!(matches!(e, Error::Json { line, .. } if line == n));
    assert!(e.source().is_some(), "the serde error is kept");
    // The whole run directory fails the same way.
    assert_eq!(
        RunDir::load(dir.path()).unwrap_err().to_string(),
        e.to_string()
    );
}

#[test]
fn a_report_of_the_wrong_shape_is_named_with_its_line() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("report.json");
    std::fs::write(
        &path,
        "{\n  \"format_version\": 2,\n  \"scenario\": \"x\",\n  \"passed\": \"yes\"\n}\n",
    )
    .unwrap();
    let e = read_report(dir.path()).unwrap_err().to_string();
    assert!(
        e.starts_with(&format!(
            "{}:4: invalid type: string \"yes\"",
            path.display()
        )),
        "{e}"
    );
}

#[test]
fn a_servo_row_that_is_not_a_number_is_named() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("servos.csv");
    std::fs::write(&path, "t_us,id,position\n0,12,15000\n10,12,fast\n").unwrap();
    let e = read_servos(dir.path()).unwrap_err();
    assert_eq!(
        e.to_string(),
        format!(
            "{}:3: column `position`: `fast` is not a valid number (invalid digit found in string)",
            path.display()
        )
    );
    assert!(e.source().is_some());
    std::fs::write(&path, "time,id,position\n").unwrap();
    let e = read_servos(dir.path()).unwrap_err().to_string();
    assert!(e.contains("servos.csv:1: no `t_us` column"), "{e}");
    std::fs::write(&path, "t_us,id,position\n5,12\n").unwrap();
    let e = read_servos(dir.path()).unwrap_err().to_string();
    assert!(
        e.contains("servos.csv:2: 2 fields, but the header names `position` as column 3"),
        "{e}"
    );
}

#[test]
fn unknown_fields_and_missing_new_fields_are_fine() {
    let (dir, _) = seed_dir();
    let run = RunDir::load(dir.path()).unwrap();
    // `report.json` has a field the readers do not know.
    assert_eq!(run.report.scenario, "sample-seed");
    let trace = run.trace.unwrap();
    assert!(trace.iter().any(|b| b.wire == "bus"));
    assert!(trace.iter().any(|b| b.wire == "ax12:mf1"));
    assert_eq!(run.report.latency["mf3"].p99_ns, 22_000);
    assert_eq!(run.report.baud("link:mf1"), support::LINK_BAUD);
    assert_eq!(run.report.baud("ax12:mf9"), 1_000_000, "default baud");
    assert_eq!(run.logs.keys().collect::<Vec<_>>(), ["mf1", "mf3"]);
    assert!(run.truncated.is_empty());
}

#[test]
fn arrivals_name_their_order() {
    let (dir, _) = seed_dir();
    let arrivals = read_report(dir.path()).unwrap().arrivals;
    assert_eq!(arrivals.len(), 1);
    assert_eq!(arrivals[0].stimulus, 0);
    assert_eq!(arrivals[0].servos[1].after_ns, Some(5_610_000));
}

/// A run directory of another format version is refused with both versions named; one from
/// before versions (times in µs) is version 1.
#[test]
fn a_run_directory_of_another_version_is_refused_naming_the_versions() {
    let (dir, mut run) = seed_dir();
    run.report.as_object_mut().unwrap().remove("format_version");
    run.write(dir.path());
    let e = RunDir::load(dir.path()).unwrap_err();
    assert!(matches!(e, Error::Version(_)), "{e:?}");
    let text = e.to_string();
    assert!(
        text.contains(&format!(
            "format_version 1, but this rig reads versions {} to {}",
            run_format::OLDEST_READABLE,
            run_format::FORMAT_VERSION
        )),
        "{text}"
    );
    // Version 2 (assertion times in ms and µs, each with its unit) still reads.
    run.report["format_version"] = serde_json::json!(2);
    run.write(dir.path());
    RunDir::load(dir.path()).expect("a version-2 run directory reads");
    run.report["format_version"] = serde_json::json!(99);
    run.write(dir.path());
    let text = RunDir::load(dir.path()).unwrap_err().to_string();
    assert!(
        text.contains("format_version 99") && text.contains("newer rig"),
        "{text}"
    );
}

/// A run killed while writing `trace.jsonl` is read up to its last whole line, and the report
/// (summary and page) says the file was cut.
#[test]
fn a_truncated_trace_is_read_to_its_last_whole_line_and_said() {
    let (dir, _) = seed_dir();
    let path = dir.path().join("trace.jsonl");
    let whole = std::fs::read_to_string(&path).unwrap();
    let rows = whole.lines().count();
    let cut = &whole[..whole.len() - 20];
    std::fs::write(&path, cut).unwrap();
    let run = RunDir::load(dir.path()).unwrap();
    assert_eq!(run.trace.as_ref().unwrap().len(), rows - 1);
    assert_eq!(run.truncated, [("trace.jsonl", rows)]);
    let said = format!("trace.jsonl was cut short at line {rows}");
    assert!(
        run.report.warnings.iter().any(|w| w.contains(&said)),
        "{:?}",
        run.report.warnings
    );
    let summary = rig_reports::summary::summarise(&run.report).text();
    assert!(summary.contains(&said), "{summary}");
    assert!(rig_reports::html::render_run(&run).contains(&said));
}

#[test]
fn write_all_writes_the_vcd_and_the_page() {
    let (dir, _) = seed_dir();
    let w = rig_reports::write_all(dir.path()).unwrap();
    assert_eq!(w.vcd, dir.path().join("bus.vcd"));
    assert_eq!(w.html, dir.path().join("report.html"));
    assert!(std::fs::read_to_string(&w.vcd)
        .unwrap()
        .contains("$timescale 1 ns $end"));
    assert!(std::fs::read_to_string(&w.html)
        .unwrap()
        .contains("sample-seed"));
}

#[test]
fn an_unwritable_directory_is_named() {
    let (dir, _) = seed_dir();
    let out = dir.path().join("no/such/dir/junit.xml");
    let e = rig_reports::junit::write(&[dir.path()], &out)
        .unwrap_err()
        .to_string();
    assert!(
        e.starts_with(&format!("cannot write {}:", out.display())),
        "{e}"
    );
}
