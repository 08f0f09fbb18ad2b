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
    text.push_str("{\"node\":\"ia\",\"start_us\":1.0}\n");
    let n = text.lines().count();
    std::fs::write(&path, text).unwrap();
    let e = read_frames(dir.path()).unwrap_err();
    assert_eq!(
        e.to_string(),
        format!("{}:{n}: missing field `end_us`", path.display())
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
        "{\n  \"scenario\": \"x\",\n  \"passed\": \"yes\"\n}\n",
    )
    .unwrap();
    let e = read_report(dir.path()).unwrap_err().to_string();
    assert!(
        e.starts_with(&format!(
            "{}:3: invalid type: string \"yes\"",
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
    // `report.json` has a field the readers do not know; bus bytes have no `wire`.
    assert_eq!(run.report.scenario, "sample-seed");
    let trace = run.trace.unwrap();
    assert!(trace.iter().any(|b| b.wire == "bus"));
    assert!(trace.iter().any(|b| b.wire == "ax12:mf1"));
    assert_eq!(run.report.latency["mf3"].p99_us, Some(22.0));
    assert_eq!(run.report.latency["mf1"].p99_us, None);
    assert_eq!(run.report.baud("link:mf1"), support::LINK_BAUD);
    assert_eq!(run.report.baud("ax12:mf9"), 1_000_000, "default baud");
    assert_eq!(run.logs.keys().collect::<Vec<_>>(), ["mf1", "mf3"]);
}

#[test]
fn arrivals_are_read_in_both_shapes() {
    let (dir, mut run) = seed_dir();
    let old = read_report(dir.path()).unwrap().arrivals();
    assert_eq!(old.len(), 1);
    assert_eq!(old[0].stimulus, None);
    assert_eq!(old[0].servos[1].after_ms, Some(5.61));
    run.report["arrivals"] = serde_json::json!([
        {"stimulus": 2, "servos": [{"id": 12, "destination": 12546, "after_ms": null}]}
    ]);
    run.write(dir.path());
    let new = read_report(dir.path()).unwrap().arrivals();
    assert_eq!(new[0].stimulus, Some(2));
    assert_eq!(new[0].servos[0].id, 12);
    assert_eq!(new[0].servos[0].after_ms, None);
    // The runner's shape: an array per order whose entries name their stimulus.
    run.report["arrivals"] = serde_json::json!([
        [{"stimulus": 3, "id": 10, "destination": 12000, "after_ms": 502.7}]
    ]);
    run.write(dir.path());
    let runner = read_report(dir.path()).unwrap().arrivals();
    assert_eq!(runner[0].stimulus, Some(3));
    assert_eq!(runner[0].servos[0].after_ms, Some(502.7));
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
