//! A firmware image checked before QEMU ever sees it: an ARM ELF with a defmt table.
use std::path::{Path, PathBuf};

use defmt_decoder::{Locations, Table};
use object::Object;

/// Why an ELF cannot be run. Each message names the cause and the fix.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum FirmwareError {
    /// The file does not exist or cannot be read.
    #[error(
        "cannot read firmware {path}: {source} (build it with `just firmware`, or check the path)"
    )]
    Unreadable {
        /// The path given.
        path: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// The file is not an ELF.
    #[error("{path} is not an ELF file (give the board binary from firmware/target/thumbv7m-none-eabi/release/, not a .bin or .hex)")]
    NotElf {
        /// The path given.
        path: PathBuf,
    },
    /// The ELF is for another architecture.
    #[error("{path} is an ELF for {arch}, not ARM Cortex-M (build the firmware for thumbv7m-none-eabi: `just firmware`)")]
    WrongArch {
        /// The path given.
        path: PathBuf,
        /// The architecture found.
        arch: String,
    },
    /// No `.defmt` section: the rig could not decode its log.
    #[error("{path} has no .defmt section, so its log cannot be decoded (link with `-Tdefmt.x` and log with defmt)")]
    NoDefmt {
        /// The path given.
        path: PathBuf,
    },
    /// The defmt table is there but unreadable (e.g. a defmt version the rig does not know).
    #[error("{path}: cannot read its defmt table: {reason} (rebuild the firmware with defmt 1.x)")]
    BadDefmt {
        /// The path given.
        path: PathBuf,
        /// The decoder's message.
        reason: String,
    },
}

/// A loaded firmware ELF with its defmt table.
pub struct Firmware {
    path: PathBuf,
    table: Table,
    locations: Locations,
}

impl std::fmt::Debug for Firmware {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Firmware")
            .field("path", &self.path)
            .finish_non_exhaustive()
    }
}

impl Firmware {
    /// Reads and checks `path`.
    pub fn load(path: impl AsRef<Path>) -> Result<Self, FirmwareError> {
        let path = path.as_ref().to_path_buf();
        let bytes = std::fs::read(&path).map_err(|source| FirmwareError::Unreadable {
            path: path.clone(),
            source,
        })?;
        if !bytes.starts_with(b"\x7fELF") {
            return Err(FirmwareError::NotElf { path });
        }
        let elf = object::File::parse(&*bytes)
            .map_err(|_| FirmwareError::NotElf { path: path.clone() })?;
        if elf.architecture() != object::Architecture::Arm {
            return Err(FirmwareError::WrongArch {
                path,
                arch: format!("{:?}", elf.architecture()),
            });
        }
        if elf.section_by_name(".defmt").is_none() {
            return Err(FirmwareError::NoDefmt { path });
        }
        let bad = |reason: String| FirmwareError::BadDefmt {
            path: path.clone(),
            reason,
        };
        let table = Table::parse(&bytes)
            .map_err(|e| bad(e.to_string()))?
            .ok_or_else(|| FirmwareError::NoDefmt { path: path.clone() })?;
        let locations = table
            .get_locations(&bytes)
            .map_err(|e| bad(e.to_string()))?;
        // QEMU runs in the run directory: give it an absolute path.
        let path = std::fs::canonicalize(&path).unwrap_or(path);
        Ok(Firmware {
            path,
            table,
            locations,
        })
    }

    /// The ELF's path.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The defmt table.
    pub fn table(&self) -> &Table {
        &self.table
    }

    /// Source locations of log statements, by table index.
    pub fn locations(&self) -> &Locations {
        &self.locations
    }
}
