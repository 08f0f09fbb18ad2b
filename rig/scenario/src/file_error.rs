//! A file the rig reads and refuses (a scenario spec, a bench file): one error type, whose
//! message is `file:line:column: what is wrong`, pointing at the offending entry.
use std::path::{Path, PathBuf};

/// Why a scenario spec or a bench file cannot be used. Messages name the file, the line and
/// what was expected.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum FileError {
    /// The file cannot be read.
    #[error("cannot read {kind} {path}: {source}")]
    Unreadable {
        /// What the file is (`scenario`, `bench file`).
        kind: &'static str,
        /// The file.
        path: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// TOML syntax or shape error (an unknown key, a wrong type, ...).
    #[error("{path}:{line}:{column}: {message}")]
    Invalid {
        /// The file.
        path: PathBuf,
        /// 1-based line.
        line: usize,
        /// 1-based column.
        column: usize,
        /// What was wrong and what was expected.
        message: String,
    },
    /// Well-formed but breaking a rule (a servo on a board that is not in the topology, a
    /// board both behind an adapter and in QEMU, ...): found when the file is loaded, before
    /// anything boots.
    #[error("{path}:{line}:{column}: {message}")]
    Inconsistent {
        /// The file.
        path: PathBuf,
        /// 1-based line of the offending entry.
        line: usize,
        /// 1-based column.
        column: usize,
        /// What is wrong, and the rule it breaks (and the fix, where there is one).
        message: String,
    },
}

impl FileError {
    /// Reads `path`, a `kind` of file.
    pub fn read(kind: &'static str, path: &Path) -> Result<String, FileError> {
        std::fs::read_to_string(path).map_err(|source| FileError::Unreadable {
            kind,
            path: path.to_path_buf(),
            source,
        })
    }

    /// Parses `text` (the contents of `path`) as TOML into `T`; an error points at its span.
    pub fn toml<T: serde::de::DeserializeOwned>(text: &str, path: &Path) -> Result<T, FileError> {
        toml::from_str(text).map_err(|e| {
            let (line, column) = e
                .span()
                .map(|span| line_col(text, span.start))
                .unwrap_or((1, 1));
            FileError::Invalid {
                path: path.to_path_buf(),
                line,
                column,
                message: e.message().trim().to_string(),
            }
        })
    }

    /// A broken rule at byte offset `at` of `text` (the contents of `path`).
    pub fn inconsistent(path: &Path, text: &str, at: usize, message: String) -> FileError {
        let (line, column) = line_col(text, at);
        FileError::Inconsistent {
            path: path.to_path_buf(),
            line,
            column,
            message,
        }
    }
}

/// 1-based line and column of byte offset `at` in `text` (for `file:line:column` errors).
pub fn line_col(text: &str, at: usize) -> (usize, usize) {
    let before = &text[..at.min(text.len())];
    let line = before.matches('\n').count() + 1;
    let column = before
        .rfind('\n')
        .map_or(before.len(), |nl| before.len() - nl - 1)
        + 1;
    (line, column)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn positions_are_one_based_and_count_columns_from_the_line_start() {
        let text = "a = 1\nbb = 2\n";
        assert_eq!(line_col(text, 0), (1, 1));
        assert_eq!(line_col(text, 6), (2, 1));
        assert_eq!(line_col(text, 9), (2, 4));
        assert_eq!(
            line_col(text, 999),
            (3, 1),
            "past the end: the last position"
        );
        let e = FileError::inconsistent(Path::new("f.toml"), text, 9, "no".into());
        assert_eq!(e.to_string(), "f.toml:2:4: no");
    }

    #[test]
    fn a_toml_error_points_at_its_span() {
        #[derive(serde::Deserialize, Debug)]
        #[allow(dead_code)]
        struct T {
            a: u8,
        }
        let e = FileError::toml::<T>("a = 1\na = 2\n", Path::new("f.toml")).unwrap_err();
        assert!(e.to_string().starts_with("f.toml:2:1: "), "{e}");
        let e = FileError::read("bench file", Path::new("/nonexistent.toml")).unwrap_err();
        assert!(
            e.to_string()
                .starts_with("cannot read bench file /nonexistent.toml: "),
            "{e}"
        );
    }
}
