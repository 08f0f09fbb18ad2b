//! Why a report cannot be written. Every message names the file (and the line, for a file
//! whose content is wrong), e.g. `runs/demo/trace.jsonl:12: missing field `end_us``.
use std::path::PathBuf;

/// Why a run directory cannot be read or a report cannot be written.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// A file of the run directory cannot be read.
    #[error("cannot read {}: {source}", path.display())]
    Read {
        /// The file.
        path: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// A report file cannot be written.
    #[error("cannot write {}: {source}", path.display())]
    Write {
        /// The file.
        path: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// A JSON or JSON-lines file holds something else than expected.
    #[error("{}:{line}: {message}", path.display())]
    Json {
        /// The file.
        path: PathBuf,
        /// 1-based line in the file.
        line: usize,
        /// What is wrong (serde's message without its position, which `line` gives).
        message: String,
        /// The parse error.
        source: serde_json::Error,
    },
    /// `servos.csv` lacks a column.
    #[error("{}:{line}: {message}", path.display())]
    Csv {
        /// The file.
        path: PathBuf,
        /// 1-based line in the file.
        line: usize,
        /// What is wrong and what was expected.
        message: String,
    },
    /// A `servos.csv` field is not a number of the column's range.
    #[error("{}:{line}: column `{column}`: `{value}` is not a valid number ({source})", path.display())]
    CsvField {
        /// The file.
        path: PathBuf,
        /// 1-based line in the file.
        line: usize,
        /// The column's name.
        column: &'static str,
        /// The field as written.
        value: String,
        /// The parse error.
        source: std::num::ParseIntError,
    },
    /// The run directory was written in a format this rig does not read (the versions named).
    #[error(transparent)]
    Version(run_format::FormatError),
    /// The XML writer failed (only on an I/O error of its output).
    #[error("cannot write JUnit XML: {source}")]
    Xml {
        /// The writer's error.
        source: std::io::Error,
    },
}

impl From<run_format::FormatError> for Error {
    fn from(e: run_format::FormatError) -> Error {
        use run_format::FormatError as F;
        match e {
            F::Read { path, source } => Error::Read { path, source },
            F::Write { path, source } => Error::Write { path, source },
            F::Json {
                path,
                line,
                message,
                source,
            } => Error::Json {
                path,
                line,
                message,
                source,
            },
            v @ F::Version { .. } => Error::Version(v),
        }
    }
}
