//! JSON-lines files (`trace.jsonl`, `frames.jsonl`): one object a line.
//!
//! A run killed mid-write leaves a last line cut short: it is dropped and the read says so
//! ([`Lines::truncated`]), so everything before it is still read. A bad line elsewhere is an
//! error naming its line.
use std::io::Write;
use std::path::Path;

use crate::FormatError;

/// The rows of a JSON-lines file.
#[derive(Debug, Clone, PartialEq)]
pub struct Lines<T> {
    /// Every whole row.
    pub rows: Vec<T>,
    /// The file ended inside a row (its writer was killed): the 1-based line that was cut,
    /// dropped from `rows`.
    pub truncated: Option<usize>,
}

/// Reads `path`: one `T` per non-blank line.
pub fn read<T: serde::de::DeserializeOwned>(path: &Path) -> Result<Lines<T>, FormatError> {
    let text = std::fs::read_to_string(path).map_err(|source| FormatError::Read {
        path: path.to_path_buf(),
        source,
    })?;
    parse(&text, path)
}

/// Parses `text` (the contents of `path`) as [`read`] does.
pub fn parse<T: serde::de::DeserializeOwned>(
    text: &str,
    path: &Path,
) -> Result<Lines<T>, FormatError> {
    let ends_whole = text.is_empty() || text.ends_with('\n');
    let lines: Vec<&str> = text.lines().collect();
    let mut rows = Vec::with_capacity(lines.len());
    for (i, line) in lines.iter().enumerate() {
        if line.trim().is_empty() {
            continue;
        }
        match serde_json::from_str(line) {
            Ok(row) => rows.push(row),
            // The last line, with no newline after it: the writer stopped mid-row.
            Err(e) if i + 1 == lines.len() && !ends_whole && e.is_eof() => {
                return Ok(Lines {
                    rows,
                    truncated: Some(i + 1),
                })
            }
            Err(source) => return Err(FormatError::json(path.to_path_buf(), i + 1, source)),
        }
    }
    Ok(Lines {
        rows,
        truncated: None,
    })
}

/// Writes `rows` to `path`, one JSON object a line.
pub fn write<T: serde::Serialize>(path: &Path, rows: &[T]) -> Result<(), FormatError> {
    let err = |source| FormatError::Write {
        path: path.to_path_buf(),
        source,
    };
    let mut f = std::io::BufWriter::new(std::fs::File::create(path).map_err(err)?);
    for row in rows {
        append(&mut f, row).map_err(err)?;
    }
    f.flush().map_err(err)
}

/// Writes `row` and its newline to `w` (a file written as a run goes: `rig record`).
pub fn append<T: serde::Serialize>(w: &mut impl Write, row: &T) -> std::io::Result<()> {
    serde_json::to_writer(&mut *w, row)?;
    w.write_all(b"\n")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(Debug, PartialEq, serde::Deserialize)]
    struct Row {
        n: u32,
    }

    #[test]
    fn a_cut_last_line_is_dropped_and_said() {
        let p = Path::new("trace.jsonl");
        let whole: Lines<Row> = parse("{\"n\":1}\n{\"n\":2}\n", p).unwrap();
        assert_eq!((whole.rows.len(), whole.truncated), (2, None));
        let cut: Lines<Row> = parse("{\"n\":1}\n{\"n\":2}\n{\"n\"", p).unwrap();
        assert_eq!(cut.rows, vec![Row { n: 1 }, Row { n: 2 }]);
        assert_eq!(cut.truncated, Some(3));
        // A whole last line without its newline is whole.
        let no_nl: Lines<Row> = parse("{\"n\":1}", p).unwrap();
        assert_eq!((no_nl.rows.len(), no_nl.truncated), (1, None));
    }

    #[test]
    fn a_bad_line_elsewhere_is_an_error_naming_it() {
        let p = Path::new("frames.jsonl");
        let e = parse::<Row>("{\"n\":1}\n{\"n\"\n{\"n\":3}\n", p).unwrap_err();
        assert!(e.to_string().starts_with("frames.jsonl:2: "), "{e}");
        // Cut, but followed by a newline: not a killed writer, a bad file.
        let e = parse::<Row>("{\"n\":1}\n{\"n\"\n", p).unwrap_err();
        assert!(e.to_string().starts_with("frames.jsonl:2: "), "{e}");
        let e = parse::<Row>("{\"n\":\"x\"}", p).unwrap_err();
        assert!(e.to_string().starts_with("frames.jsonl:1: "), "{e}");
    }
}
