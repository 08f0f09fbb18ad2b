//! `rig run` on bad input: a malformed spec, a missing spec, a firmware image that does not
//! exist. Each ends with one `rig: error:` line naming the cause (and the file and line, or
//! the node), and exit status 2; nothing is booted.
use std::path::Path;
use std::process::Command;

fn rig_run(spec: &Path) -> (i32, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_rig"))
        .arg("run")
        .arg(spec)
        .arg("--out")
        .arg(spec.with_extension("out"))
        .output()
        .expect("rig runs");
    let stderr = String::from_utf8_lossy(&out.stderr).trim().to_string();
    (out.status.code().unwrap_or(-1), stderr)
}

fn last_error_line(stderr: &str) -> &str {
    let last = stderr.lines().last().unwrap_or("");
    assert!(last.starts_with("rig: error: "), "{stderr}");
    last
}

const GOOD_HEAD: &str = r#"name = "bad-input"
description = "a spec for the bad-input tests"
duration_ms = 100

[[node]]
kind = "emulated-ia"
name = "ia"
poll = [1]
"#;

#[test]
fn malformed_spec_names_file_line_and_expectation() {
    let dir = tempfile::tempdir().unwrap();
    let spec = dir.path().join("spec.toml");
    std::fs::write(
        &spec,
        GOOD_HEAD.replace("duration_ms = 100", "duration_ms = \"long\""),
    )
    .unwrap();
    let (code, err) = rig_run(&spec);
    assert_eq!(code, 2, "{err}");
    let line = last_error_line(&err);
    assert!(line.contains("spec.toml:3:"), "file and line: {line}");
    assert!(
        line.contains("u64") || line.contains("integer"),
        "what was expected: {line}"
    );
}

#[test]
fn missing_spec_is_named() {
    let (code, err) = rig_run(Path::new("/nonexistent/scenario.toml"));
    assert_eq!(code, 2, "{err}");
    assert!(
        last_error_line(&err).contains("/nonexistent/scenario.toml"),
        "{err}"
    );
}

#[test]
fn unknown_firmware_names_the_node_and_the_image() {
    let dir = tempfile::tempdir().unwrap();
    let spec = dir.path().join("spec.toml");
    let text = format!(
        "{GOOD_HEAD}\n[[node]]\nkind = \"qemu\"\nname = \"mf1\"\nfirmware = \"{}\"\naddress = 1\n",
        dir.path().join("no-such-image").display()
    );
    std::fs::write(&spec, text).unwrap();
    let (code, err) = rig_run(&spec);
    assert_eq!(code, 2, "{err}");
    let line = last_error_line(&err);
    assert!(line.contains("node mf1"), "names the node: {line}");
    assert!(line.contains("no-such-image"), "names the image: {line}");
    assert!(!err.contains("booting"), "nothing is booted: {err}");
}
