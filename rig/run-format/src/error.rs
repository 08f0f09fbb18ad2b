//! Why a run directory's file could not be read or written.
use std::path::PathBuf;

/// A run directory's file could not be read or written.
#[derive(Debug, thiserror::Error)]
pub enum FormatError {
    /// The file could not be read.
    #[error("{path}: {source}")]
    Read {
        /// The file.
        path: PathBuf,
        /// What the system said.
        #[source]
        source: std::io::Error,
    },
    /// The file could not be written.
    #[error("writing {path}: {source}")]
    Write {
        /// The file.
        path: PathBuf,
        /// What the system said.
        #[source]
        source: std::io::Error,
    },
    /// A line of the file is not what the format says.
    #[error("{path}:{line}: {message}")]
    Json {
        /// The file.
        path: PathBuf,
        /// Its line, from 1.
        line: usize,
        /// What is wrong (serde's message without its position, which `line` gives).
        message: String,
        /// What serde said.
        #[source]
        source: serde_json::Error,
    },
    /// The run directory was written in a format this rig does not read.
    #[error(
        "{path}: format_version {found}, but this rig reads versions {oldest} to {newest}{hint}"
    )]
    Version {
        /// `report.json`.
        path: PathBuf,
        /// The version the file says (1 when it says none: written before versions).
        found: u32,
        /// The oldest version this rig reads.
        oldest: u32,
        /// The newest.
        newest: u32,
        /// What to do about it.
        hint: &'static str,
    },
}

impl FormatError {
    /// A JSON error at `line` of `path`, its message stripped of serde's own position.
    pub fn json(path: PathBuf, line: usize, source: serde_json::Error) -> FormatError {
        let full = source.to_string();
        let message = match full.rfind(" at line ") {
            Some(at) if full[at..].contains(" column ") => full[..at].to_string(),
            _ => full,
        };
        FormatError::Json {
            path,
            line,
            message,
            source,
        }
    }

    /// The file concerned.
    pub fn path(&self) -> &std::path::Path {
        match self {
            FormatError::Read { path, .. }
            | FormatError::Write { path, .. }
            | FormatError::Json { path, .. }
            | FormatError::Version { path, .. } => path,
        }
    }

    /// The file is not there.
    pub fn is_not_found(&self) -> bool {
        matches!(self, FormatError::Read { source, .. } if source.kind() == std::io::ErrorKind::NotFound)
    }
}
