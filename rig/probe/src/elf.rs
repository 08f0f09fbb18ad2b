//! A board image as the rig reads it before flashing: its class and machine, its loadable
//! segments (at their load addresses), the identity the bsp wrote into it (`RIG_BOARD_ID`)
//! and the address of its RTT control block (`_SEGGER_RTT`).
use std::path::{Path, PathBuf};

use object::{
    elf, read::elf::ProgramHeader as _, Architecture, Object, ObjectSection, ObjectSymbol,
};

/// Bytes of the `RIG_BOARD_ID` record (`bsp::board_id::LEN`).
pub const BOARD_ID_LEN: usize = 64;

/// Why an image cannot be read.
#[derive(Debug, thiserror::Error)]
pub enum ElfError {
    /// The file cannot be read.
    #[error("cannot read {path}: {source}")]
    Read {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    /// Not an ELF object.
    #[error("{path} is not an ELF file ({source}): pass the board image cargo built, e.g. firmware/target/lpc/thumbv7m-none-eabi/release/mf (just firmware-lpc)")]
    Parse {
        path: PathBuf,
        #[source]
        source: object::Error,
    },
    /// A program header points past the end of the file.
    #[error("{path} is cut short: its loadable segment at {address:#010x} lies past the end of the file; rebuild it")]
    SegmentOutsideFile { path: PathBuf, address: u64 },
    /// An ELF, but not a 32-bit ARM one.
    #[error("{path} is a {found} ELF, not a 32-bit ARM one: it was built for another machine; build the board image for thumbv7m-none-eabi (just firmware-lpc)")]
    NotArm32 { path: PathBuf, found: String },
}

/// One loadable segment: bytes to place at `address` (its load address, LMA).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Segment {
    /// Load address.
    pub address: u64,
    /// Contents (the file bytes; a segment's zero-filled tail is not loaded).
    pub data: Vec<u8>,
}

impl Segment {
    /// The addresses the segment covers.
    pub fn range(&self) -> std::ops::Range<u64> {
        self.address..self.address + self.data.len() as u64
    }
}

/// The identity the bsp writes into every board image: `rig-board-id/1 chip=<chip> board=<board>`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct BoardId {
    /// `bsp::CHIP`: "LPC1769", "LPC1347", "lm3s6965 (QEMU)".
    pub chip: String,
    /// `BoardKind::name`: "IA", "MF", "POWER".
    pub board: String,
}

impl BoardId {
    /// Parses the record's bytes (NUL-padded ASCII); `None` when it is not one.
    pub fn parse(bytes: &[u8]) -> Option<Self> {
        let end = bytes.iter().position(|&b| b == 0).unwrap_or(bytes.len());
        let text = std::str::from_utf8(&bytes[..end]).ok()?;
        let rest = text.strip_prefix("rig-board-id/1 chip=")?;
        let (chip, board) = rest.rsplit_once(" board=")?;
        Some(Self {
            chip: chip.to_string(),
            board: board.to_string(),
        })
    }
}

/// A board image, read and parsed.
#[derive(Debug, Clone)]
pub struct Elf {
    path: PathBuf,
    bytes: Vec<u8>,
    segments: Vec<Segment>,
    board_id: Option<BoardId>,
    rtt_control_block: Option<u64>,
}

impl Elf {
    /// Reads and parses the image at `path`.
    pub fn read(path: &Path) -> Result<Self, ElfError> {
        let bytes = std::fs::read(path).map_err(|source| ElfError::Read {
            path: path.to_path_buf(),
            source,
        })?;
        Self::parse(path, bytes)
    }

    /// Parses an image's bytes (`path` names it in errors).
    pub fn parse(path: &Path, bytes: Vec<u8>) -> Result<Self, ElfError> {
        let path = path.to_path_buf();
        let file = object::File::parse(&*bytes).map_err(|source| ElfError::Parse {
            path: path.clone(),
            source,
        })?;
        let object::File::Elf32(elf32) = &file else {
            return Err(ElfError::NotArm32 {
                found: format!("64-bit {:?}", file.architecture()),
                path,
            });
        };
        if file.architecture() != Architecture::Arm {
            return Err(ElfError::NotArm32 {
                found: format!("32-bit {:?}", file.architecture()),
                path,
            });
        }
        let endian = elf32.endian();
        let mut segments = Vec::new();
        for ph in elf32.elf_program_headers() {
            if ph.p_type(endian) != elf::PT_LOAD || ph.p_filesz(endian) == 0 {
                continue;
            }
            let data = ph
                .data(endian, &*bytes)
                .map_err(|()| ElfError::SegmentOutsideFile {
                    path: path.clone(),
                    address: u64::from(ph.p_paddr(endian)),
                })?;
            segments.push(Segment {
                address: u64::from(ph.p_paddr(endian)),
                data: data.to_vec(),
            });
        }
        segments.sort_by_key(|s| s.address);
        let symbol_bytes = |name: &str| -> Option<Vec<u8>> {
            let sym = file.symbols().find(|s| s.name() == Ok(name))?;
            let section = file.section_by_index(sym.section_index()?).ok()?;
            let data = section.data_range(sym.address(), sym.size()).ok()??;
            Some(data.to_vec())
        };
        let board_id = symbol_bytes("RIG_BOARD_ID").and_then(|b| BoardId::parse(&b));
        let rtt_control_block = file
            .symbols()
            .find(|s| s.name() == Ok("_SEGGER_RTT") && s.section_index().is_some())
            .map(|s| s.address());
        Ok(Self {
            path,
            bytes,
            segments,
            board_id,
            rtt_control_block,
        })
    }

    /// Where the image was read from.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The whole file (defmt's tables live in it).
    pub fn bytes(&self) -> &[u8] {
        &self.bytes
    }

    /// The loadable segments, by load address.
    pub fn segments(&self) -> &[Segment] {
        &self.segments
    }

    /// The chip and board the image says it was built for, if it carries `RIG_BOARD_ID`.
    pub fn board_id(&self) -> Option<&BoardId> {
        self.board_id.as_ref()
    }

    /// The address of the RTT control block (`_SEGGER_RTT`), if the image logs over RTT.
    pub fn rtt_control_block(&self) -> Option<u64> {
        self.rtt_control_block
    }
}
