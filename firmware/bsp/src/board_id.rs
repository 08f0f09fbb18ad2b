//! The image's identity, machine-readable: which chip and which board it was built for, so the
//! rig refuses to flash an image onto the wrong board (`rig flash`, crate `rig-probe`).
//!
//! Each board binary places one [`BoardId`] record in flash under the symbol `RIG_BOARD_ID`
//! with [`board_id!`](crate::board_id). The record is 64 bytes of ASCII, NUL-padded:
//! `rig-board-id/1 chip=LPC1769 board=MF`. The rig reads it from the ELF's symbol table; it
//! costs 64 bytes of flash and no code.

/// Bytes in the record.
pub const LEN: usize = 64;

/// The record placed under `RIG_BOARD_ID`.
pub type BoardId = [u8; LEN];

/// Builds the record `rig-board-id/1 chip=<chip> board=<board>` at compile time.
///
/// Panics (at compile time, in a `static`) when the text does not fit in [`LEN`] bytes.
pub const fn record(chip: &str, board: &str) -> BoardId {
    let mut out = [0u8; LEN];
    let mut at = 0;
    at = put(&mut out, at, b"rig-board-id/1 chip=");
    at = put(&mut out, at, chip.as_bytes());
    at = put(&mut out, at, b" board=");
    put(&mut out, at, board.as_bytes());
    out
}

const fn put(out: &mut BoardId, mut at: usize, bytes: &[u8]) -> usize {
    let mut i = 0;
    while i < bytes.len() {
        assert!(at < LEN, "board id record longer than 64 bytes");
        out[at] = bytes[i];
        at += 1;
        i += 1;
    }
    at
}

/// Places the image's identity record (chip from the selected bsp feature, board from the
/// argument, a `BoardKind`) in flash under the unmangled symbol `RIG_BOARD_ID`:
/// `bsp::board_id!(BoardKind::MultiFunction);` at the top level of a board binary.
#[macro_export]
macro_rules! board_id {
    ($kind:expr) => {
        #[no_mangle]
        #[used]
        static RIG_BOARD_ID: $crate::board_id::BoardId =
            $crate::board_id::record($crate::CHIP, $kind.name());
    };
}
