//! A run directory's format files: reading them (version-checked, tolerant of a run killed
//! mid-write) and writing them.
use std::path::Path;

use crate::jsonl::{self, Lines};
use crate::{FormatError, Frame, Report, WireByte, FORMAT_VERSION, OLDEST_READABLE};

/// `report.json`.
pub const REPORT: &str = "report.json";
/// `trace.jsonl`.
pub const TRACE: &str = "trace.jsonl";
/// `frames.jsonl`.
pub const FRAMES: &str = "frames.jsonl";

/// The format files of a run directory.
#[derive(Debug, Clone, PartialEq)]
pub struct RunFiles {
    /// `report.json`.
    pub report: Report,
    /// `trace.jsonl`, if there.
    pub trace: Option<Lines<WireByte>>,
    /// `frames.jsonl`, if there.
    pub frames: Option<Lines<Frame>>,
}

impl RunFiles {
    /// Reads `dir`: `report.json` must be there (and of a version this rig reads);
    /// `trace.jsonl` and `frames.jsonl` may be missing, or cut short by a killed run.
    pub fn read(dir: &Path) -> Result<RunFiles, FormatError> {
        Ok(RunFiles {
            report: read_report(dir)?,
            trace: optional(jsonl::read(&dir.join(TRACE)))?,
            frames: optional(jsonl::read(&dir.join(FRAMES)))?,
        })
    }
}

/// `Ok(None)` for a file that is not there.
fn optional<T>(r: Result<T, FormatError>) -> Result<Option<T>, FormatError> {
    match r {
        Ok(v) => Ok(Some(v)),
        Err(e) if e.is_not_found() => Ok(None),
        Err(e) => Err(e),
    }
}

/// Reads `dir/report.json`, refusing a version this rig cannot read (naming both).
pub fn read_report(dir: &Path) -> Result<Report, FormatError> {
    let path = dir.join(REPORT);
    let text = std::fs::read_to_string(&path).map_err(|source| FormatError::Read {
        path: path.clone(),
        source,
    })?;
    parse_report(&text, &path)
}

/// Parses `text`, the contents of `path`, as a `report.json`.
pub fn parse_report(text: &str, path: &Path) -> Result<Report, FormatError> {
    let json_err = |source: serde_json::Error| {
        FormatError::json(path.to_path_buf(), source.line().max(1), source)
    };
    let value: serde_json::Value = serde_json::from_str(text).map_err(json_err)?;
    let found = value
        .get("format_version")
        .and_then(serde_json::Value::as_u64)
        .map_or(1, |v| u32::try_from(v).unwrap_or(u32::MAX));
    if !(OLDEST_READABLE..=FORMAT_VERSION).contains(&found) {
        return Err(FormatError::Version {
            path: path.to_path_buf(),
            found,
            oldest: OLDEST_READABLE,
            newest: FORMAT_VERSION,
            hint: if found < OLDEST_READABLE {
                " (written by an older rig, whose times were µs: run the scenario again)"
            } else {
                " (written by a newer rig: update this one)"
            },
        });
    }
    // Parse the text again (not the value) so an error names its line.
    serde_json::from_str(text).map_err(json_err)
}

/// Writes `report` to `dir/report.json`.
pub fn write_report(dir: &Path, report: &Report) -> Result<(), FormatError> {
    let path = dir.join(REPORT);
    let text = serde_json::to_string_pretty(report).expect("a report serialises");
    std::fs::write(&path, text).map_err(|source| FormatError::Write { path, source })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Clock;

    #[test]
    fn a_report_reads_back() {
        let dir = tempfile::tempdir().unwrap();
        let mut r = Report::new("seed", Clock::Virtual);
        r.warnings.push("w".into());
        write_report(dir.path(), &r).unwrap();
        let files = RunFiles::read(dir.path()).unwrap();
        assert_eq!(files.report, r);
        assert_eq!((files.trace, files.frames), (None, None));
    }

    #[test]
    fn other_versions_are_refused_naming_both() {
        let p = Path::new("runs/x/report.json");
        let old = parse_report(r#"{"scenario": "x", "passed": true}"#, p).unwrap_err();
        assert_eq!(
            old.to_string(),
            format!(
                "runs/x/report.json: format_version 1, but this rig reads versions {OLDEST_READABLE} to {FORMAT_VERSION} (written by an older rig, whose times were µs: run the scenario again)"
            )
        );
        let newer = format!(
            r#"{{"format_version": {}, "scenario": "x", "passed": true, "clock": {{}}}}"#,
            FORMAT_VERSION + 1
        );
        let e = parse_report(&newer, p).unwrap_err();
        assert!(e.to_string().contains("update this one"), "{e}");
        let ok = format!(
            r#"{{"format_version": {FORMAT_VERSION}, "scenario": "x", "passed": true, "clock": {{}}}}"#
        );
        assert_eq!(parse_report(&ok, p).unwrap().scenario, "x");
    }

    #[test]
    fn a_bad_report_names_its_line() {
        let p = Path::new("report.json");
        let text = format!("{{\n\"format_version\": {FORMAT_VERSION},\n\"scenario\": 3\n}}");
        let e = parse_report(&text, p).unwrap_err();
        assert!(e.to_string().starts_with("report.json:3: "), "{e}");
    }
}
