//! The checks an image passes before anything is written to a board (issue 11, item 6): an
//! ELF built for another chip or board is refused here, before a probe is opened. What passes
//! is a [`FlashImage`], the only thing a [`BoardProbe`](crate::BoardProbe) flashes.
use std::{ops::Range, path::PathBuf};

use crate::{elf::Segment, Board, Chip, Elf, MemoryLayout};

/// Offset of the LPC boot ROM's vector-table checksum (words 0..=7 sum to zero).
pub const CHECKSUM_OFFSET: usize = 0x1C;

/// Why an image is refused for a chip or board.
#[derive(Debug, thiserror::Error)]
pub enum ImageError {
    /// The image carries no `RIG_BOARD_ID`: built before the bsp wrote one, or not a board image.
    #[error("{path} carries no board identity (symbol RIG_BOARD_ID): it is not a board image of this project, or an old one; rebuild it (just firmware-lpc)")]
    NoBoardId { path: PathBuf },
    /// The image was built for another chip (a QEMU image, or the other LPC).
    #[error("{path} was built for the {found} chip, not the {expected}: build it for the {expected} (just firmware-lpc) or pass --chip {arg}", arg = suggest_chip(found))]
    WrongChip {
        path: PathBuf,
        found: String,
        expected: Chip,
    },
    /// The image was built for another board.
    #[error("{path} is the {found} board's image, not the {expected} board's: flash firmware/target/lpc/thumbv7m-none-eabi/release/{file} instead, or pass --board {found_arg}", file = expected.arg(), found_arg = found.to_lowercase())]
    WrongBoard {
        path: PathBuf,
        found: String,
        expected: Board,
    },
    /// The board named and the chip named do not go together.
    #[error("the {board} board carries an {}, not an {chip}: pass --chip {}", board.chip(), board.chip().arg())]
    BoardNotOnChip { board: Board, chip: Chip },
    /// A segment falls outside the chip's flash.
    #[error("{path}: {len} bytes at {start:#010x}..{end:#010x} fall outside the {chip}'s flash ({flash}): the image was linked for another memory map; build it with the {chip}'s memory.x (just firmware-lpc)", start = range.start, end = range.end, len = range.end - range.start, flash = show(flash))]
    OutsideFlash {
        path: PathBuf,
        range: Range<u64>,
        chip: Chip,
        flash: Vec<Range<u64>>,
    },
    /// No vector table at address 0: the boot ROM would not start it.
    #[error("{path} has nothing at address 0 (the vector table the {chip}'s boot ROM starts from): it is not a bootable image")]
    NoVectorTable { path: PathBuf, chip: Chip },
    /// The image's RTT control block is not in the chip's RAM.
    #[error(
        "{path}: the RTT control block _SEGGER_RTT at {address:#010x} is not in the {chip}'s RAM"
    )]
    RttOutsideRam {
        path: PathBuf,
        address: u64,
        chip: Chip,
    },
}

fn suggest_chip(found: &str) -> &'static str {
    Chip::ALL
        .into_iter()
        .find(|c| c.name() == found)
        .map_or("lpc1769|lpc1347 with that chip's image", Chip::arg)
}

fn show(ranges: &[Range<u64>]) -> String {
    ranges
        .iter()
        .map(|r| format!("{:#010x}..{:#010x}", r.start, r.end))
        .collect::<Vec<_>>()
        .join(", ")
}

/// An image that passed the checks for one chip (and board), with the boot ROM's vector-table
/// checksum written into it: what gets written to flash, byte for byte.
#[derive(Debug, Clone)]
pub struct FlashImage {
    chip: Chip,
    board: Option<Board>,
    path: PathBuf,
    segments: Vec<Segment>,
    rtt_control_block: Option<u64>,
}

impl FlashImage {
    /// Checks `elf` against `chip` (and `board` when given), using the chip's memory map from
    /// its target description: the image's `RIG_BOARD_ID` names this chip (and board), every
    /// loadable segment lies in the chip's flash, there is a vector table at 0, and the RTT
    /// control block (if any) is in RAM. Then writes the vector-table checksum at 0x1C.
    pub fn check(
        elf: &Elf,
        chip: Chip,
        board: Option<Board>,
        layout: &MemoryLayout,
    ) -> Result<Self, ImageError> {
        let path = elf.path().to_path_buf();
        if let Some(board) = board {
            if board.chip() != chip {
                return Err(ImageError::BoardNotOnChip { board, chip });
            }
        }
        let id = elf
            .board_id()
            .ok_or_else(|| ImageError::NoBoardId { path: path.clone() })?;
        if id.chip != chip.name() {
            return Err(ImageError::WrongChip {
                path,
                found: id.chip.clone(),
                expected: chip,
            });
        }
        if let Some(board) = board {
            if id.board != board.id_name() {
                return Err(ImageError::WrongBoard {
                    path,
                    found: id.board.clone(),
                    expected: board,
                });
            }
        }
        for segment in elf.segments() {
            if !layout.in_flash(&segment.range()) {
                return Err(ImageError::OutsideFlash {
                    path,
                    range: segment.range(),
                    chip,
                    flash: layout.flash.clone(),
                });
            }
        }
        if let Some(address) = elf.rtt_control_block() {
            if !layout.in_ram(&(address..address + 1)) {
                return Err(ImageError::RttOutsideRam {
                    path,
                    address,
                    chip,
                });
            }
        }
        let mut segments = elf.segments().to_vec();
        let vectors = segments
            .iter_mut()
            .find(|s| s.address == 0 && s.data.len() >= CHECKSUM_OFFSET + 4)
            .ok_or_else(|| ImageError::NoVectorTable {
                path: path.clone(),
                chip,
            })?;
        write_checksum(&mut vectors.data);
        Ok(Self {
            chip,
            board,
            path,
            segments,
            rtt_control_block: elf.rtt_control_block(),
        })
    }

    /// The chip the image was checked for.
    pub fn chip(&self) -> Chip {
        self.chip
    }

    /// The board it was checked for, if one was named.
    pub fn board(&self) -> Option<Board> {
        self.board
    }

    /// The ELF it came from.
    pub fn path(&self) -> &std::path::Path {
        &self.path
    }

    /// What to write, by load address (vector-table checksum included).
    pub fn segments(&self) -> &[Segment] {
        &self.segments
    }

    /// Bytes to write.
    pub fn len(&self) -> u64 {
        self.segments.iter().map(|s| s.data.len() as u64).sum()
    }

    /// Whether there is nothing to write (never, for a checked image).
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The RTT control block's address, if the image logs over RTT.
    pub fn rtt_control_block(&self) -> Option<u64> {
        self.rtt_control_block
    }
}

/// Sets word 7 of the vector table so that words 0..=7 sum to zero (the LPC boot ROM's
/// "valid user code" criterion; firmware/flash-algo writes the same word on the chip).
pub fn write_checksum(vectors: &mut [u8]) {
    let sum = vectors[..CHECKSUM_OFFSET]
        .chunks_exact(4)
        .map(|w| u32::from_le_bytes([w[0], w[1], w[2], w[3]]))
        .fold(0u32, u32::wrapping_add);
    vectors[CHECKSUM_OFFSET..CHECKSUM_OFFSET + 4]
        .copy_from_slice(&sum.wrapping_neg().to_le_bytes());
}
