//! The raw frame layer: wire constants, raw encoder and the streaming [`FrameDecoder`].
//!
//! ```text
//! offset  size  field
//! 0       1     SYNC0 = 0xA5
//! 1       1     SYNC1 = 0x50 | version   (version 1 → 0x51)
//! 2       1     destination address
//! 3       1     source address
//! 4       1     instruction code
//! 5       1     LEN = payload length in bytes (0..=120)
//! 6       LEN   payload (little-endian fields)
//! 6+LEN   2     CRC-16/IBM-3740 over bytes 0..6+LEN, high byte first
//! ```

use core::fmt;

use crc::{Crc, CRC_16_IBM_3740};
use heapless::Vec;

/// First sync byte.
pub const SYNC0: u8 = 0xA5;
/// High nibble of the second sync byte; the low nibble is the protocol version.
pub const SYNC1_BASE: u8 = 0x50;
/// The protocol version this crate writes.
pub const VERSION: u8 = 1;
/// Versions this crate decodes (old traces keep decoding when the version is bumped).
pub const SUPPORTED_VERSIONS: &[u8] = &[1];
/// Header length: sync (2), destination, source, instruction, length.
pub const HEADER_LEN: usize = 6;
/// CRC length.
pub const CRC_LEN: usize = 2;
/// Bytes of a frame that are not payload.
pub const OVERHEAD: usize = HEADER_LEN + CRC_LEN;
/// Maximum frame size: fits the 128-byte RX/TX buffers of every board and bounds the bus
/// occupancy of one frame to 1.28 ms at 1 Mbaud.
pub const MAX_FRAME: usize = 128;
/// Maximum payload length (`MAX_FRAME - OVERHEAD`): room for `MoveServos` of 23 servos.
pub const MAX_PAYLOAD: usize = MAX_FRAME - OVERHEAD;

/// The CRC: CRC-16/IBM-3740 (a.k.a. CRC-16/CCITT-FALSE: poly 0x1021, init 0xFFFF, no
/// reflection, no final XOR; check value 0x29B1).
pub static CRC: Crc<u16> = Crc::<u16>::new(&CRC_16_IBM_3740);

/// Computes the frame CRC over `bytes` (sync to end of payload).
pub fn crc16(bytes: &[u8]) -> u16 {
    CRC.checksum(bytes)
}

/// The second sync byte for `version`.
pub const fn sync1(version: u8) -> u8 {
    SYNC1_BASE | (version & 0x0F)
}

/// Byte range of a frame (or of the bytes an error is about) in the decoder's input stream,
/// counted from the first byte ever pushed (offset 0).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct Span {
    /// Stream offset of the first byte.
    pub start: u64,
    /// Number of bytes.
    pub len: usize,
}

impl Span {
    /// Stream offset one past the last byte.
    pub const fn end(&self) -> u64 {
        self.start + self.len as u64
    }
}

/// The header of a frame, as received (addresses and instruction not validated).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct RawHeader {
    /// Protocol version (low nibble of SYNC1).
    pub version: u8,
    /// Destination address byte.
    pub dst: u8,
    /// Source address byte.
    pub src: u8,
    /// Instruction code.
    pub instruction: u8,
    /// Payload length.
    pub len: u8,
}

/// A frame whose sync, length and CRC are valid; nothing else is checked. This is what the
/// rig's trace decoder records even for instructions it does not know.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RawFrame {
    /// The header.
    pub header: RawHeader,
    /// The payload bytes.
    pub payload: Vec<u8, MAX_PAYLOAD>,
    /// The received CRC.
    pub crc: u16,
    /// Where the frame was in the input stream.
    pub span: Span,
}

/// Why bytes could not be turned into a frame or a message.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub enum DecodeError {
    /// The CRC does not match.
    BadCrc {
        /// CRC computed over the received bytes.
        computed: u16,
        /// CRC received.
        received: u16,
    },
    /// The length byte exceeds [`MAX_PAYLOAD`].
    TooLong {
        /// The declared payload length.
        len: u8,
    },
    /// The frame ended early: the line went idle, or a new frame started inside it (a valid
    /// sync was found inside a frame whose CRC then failed).
    Truncated {
        /// Frame length announced by the header, if the header was complete.
        expected: Option<usize>,
        /// Bytes received before the cut.
        got: usize,
    },
    /// SYNC1 carries a version this crate cannot decode.
    UnsupportedVersion {
        /// The version nibble.
        version: u8,
    },
    /// The destination or source byte is not a valid address (or the source is broadcast).
    InvalidAddress {
        /// `"destination"` or `"source"`.
        field: &'static str,
        /// The byte.
        value: u8,
    },
    /// The instruction code is not in the table (the raw frame is valid).
    UnknownInstruction {
        /// The code.
        code: u8,
    },
    /// The payload does not fit the instruction's layout.
    Malformed {
        /// The instruction.
        instruction: crate::Instruction,
        /// What is wrong.
        error: crate::PayloadError,
    },
}

impl fmt::Display for DecodeError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            DecodeError::BadCrc { computed, received } => write!(
                f,
                "bad CRC: received 0x{received:04X}, computed 0x{computed:04X}"
            ),
            DecodeError::TooLong { len } => write!(
                f,
                "frame too long: payload length {len} exceeds the maximum of {MAX_PAYLOAD}"
            ),
            DecodeError::Truncated {
                expected: Some(e),
                got,
            } => write!(f, "truncated frame: {got} of {e} bytes received"),
            DecodeError::Truncated {
                expected: None,
                got,
            } => write!(f, "truncated frame: only {got} header bytes received"),
            DecodeError::UnsupportedVersion { version } => {
                write!(f, "unsupported protocol version {version}")
            }
            DecodeError::InvalidAddress { field, value } => {
                write!(f, "invalid {field} address 0x{value:02X}")
            }
            DecodeError::UnknownInstruction { code } => {
                write!(f, "unknown instruction 0x{code:02X}")
            }
            DecodeError::Malformed { instruction, error } => {
                write!(f, "malformed {instruction} payload: {error}")
            }
        }
    }
}

#[cfg(feature = "std")]
impl std::error::Error for DecodeError {}

#[cfg(feature = "defmt")]
impl defmt::Format for DecodeError {
    fn format(&self, f: defmt::Formatter) {
        defmt::write!(f, "{}", defmt::Display2Format(self))
    }
}

/// Writes a frame from raw parts (no validation of addresses or instruction: the rig uses this
/// to inject unknown instructions). Returns the frame length.
pub fn encode_raw(
    version: u8,
    dst: u8,
    src: u8,
    instruction: u8,
    payload: &[u8],
    out: &mut [u8],
) -> Result<usize, crate::EncodeError> {
    if payload.len() > MAX_PAYLOAD {
        return Err(crate::EncodeError::PayloadTooLong { len: payload.len() });
    }
    let needed = OVERHEAD + payload.len();
    let available = out.len();
    let frame = out
        .get_mut(..HEADER_LEN + payload.len())
        .filter(|_| available >= needed)
        .ok_or(crate::EncodeError::BufferTooSmall { needed, available })?;
    let (head, body) = frame.split_at_mut(HEADER_LEN);
    // The length byte (head[5]) is written by `seal`.
    head.copy_from_slice(&[SYNC0, sync1(version), dst, src, instruction, 0]);
    body.copy_from_slice(payload);
    seal(out, payload.len())
}

/// Finalises a frame whose header and payload are already in `out[..HEADER_LEN + len]`:
/// writes the length byte and the CRC, returns the frame length.
pub(crate) fn seal(out: &mut [u8], len: usize) -> Result<usize, crate::EncodeError> {
    let total = OVERHEAD + len;
    let available = out.len();
    let frame = out
        .get_mut(..total)
        .ok_or(crate::EncodeError::BufferTooSmall {
            needed: total,
            available,
        })?;
    let (content, crc_bytes) = frame.split_at_mut(HEADER_LEN + len);
    if let Some(l) = content.get_mut(5) {
        *l = len as u8;
    }
    let crc = crc16(content).to_be_bytes();
    for (d, s) in crc_bytes.iter_mut().zip(crc) {
        *d = s;
    }
    Ok(total)
}

/// Decoder statistics.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct Stats {
    /// Frames with a valid CRC.
    pub frames: u32,
    /// Errors reported.
    pub errors: u32,
    /// Bytes skipped while hunting for a sync.
    pub skipped: u64,
}

/// Streaming frame decoder: feed it one byte at a time (e.g. from the UART RX interrupt).
///
/// It holds at most one frame (128 bytes). It hunts for `A5 5v`, reads the header, waits for
/// `LEN` payload bytes and the CRC, then reports a [`RawFrame`] or a [`DecodeError`]. After an
/// error it rescans from the byte after the failed sync, so a good frame that starts inside
/// garbage (or inside a frame broken by a collision) is still found.
///
/// Because of that rescan, one input byte can reveal more than one event: after any event,
/// call [`poll`](Self::poll) until it returns `None` (or use [`events`](Self::events)).
/// Nothing is lost if you don't, events are only delayed to the next `push`.
#[derive(Clone)]
pub struct FrameDecoder {
    buf: [u8; MAX_FRAME],
    len: usize,
    /// Stream offset of `buf[0]`.
    base: u64,
    /// `scan` can't decide anything before `len` reaches `need`; 0 = scan pending.
    need: usize,
    idle: bool,
    last_span: Span,
    stats: Stats,
}

impl Default for FrameDecoder {
    fn default() -> Self {
        Self::new()
    }
}

impl fmt::Debug for FrameDecoder {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("FrameDecoder")
            .field("buffered", &self.buffered())
            .field("base", &self.base)
            .field("stats", &self.stats)
            .finish()
    }
}

impl FrameDecoder {
    /// A decoder at stream offset 0.
    pub const fn new() -> Self {
        FrameDecoder {
            buf: [0; MAX_FRAME],
            len: 0,
            base: 0,
            need: 1,
            idle: false,
            last_span: Span { start: 0, len: 0 },
            stats: Stats {
                frames: 0,
                errors: 0,
                skipped: 0,
            },
        }
    }

    /// Forgets any partial frame (the stream offset keeps counting).
    pub fn reset(&mut self) {
        self.base += self.len as u64;
        self.len = 0;
        self.need = 1;
        self.idle = false;
    }

    /// Bytes currently buffered (a partial frame, or bytes awaiting a rescan).
    pub fn buffered(&self) -> &[u8] {
        self.buf.get(..self.len).unwrap_or(&[])
    }

    /// Stream offset of the next byte to be pushed.
    pub fn stream_offset(&self) -> u64 {
        self.base + self.len as u64
    }

    /// Span of the last reported frame or error.
    pub fn last_span(&self) -> Span {
        self.last_span
    }

    /// Counters.
    pub fn stats(&self) -> Stats {
        self.stats
    }

    /// Feeds one received byte.
    #[inline(always)]
    pub fn push(&mut self, byte: u8) -> Option<Result<RawFrame, DecodeError>> {
        // Fast paths (hunting for a sync, or inside a frame) stay inline and tiny.
        if self.len == 0 {
            if byte != SYNC0 {
                self.base += 1;
                self.stats.skipped += 1;
                return None;
            }
        } else if self.len + 1 < self.need {
            if let Some(slot) = self.buf.get_mut(self.len) {
                *slot = byte;
                self.len += 1;
                return None;
            }
        }
        self.push_slow(byte)
    }

    #[inline(never)]
    fn push_slow(&mut self, byte: u8) -> Option<Result<RawFrame, DecodeError>> {
        self.idle = false;
        match self.buf.get_mut(self.len) {
            Some(slot) => *slot = byte,
            None => {
                // Unreachable by construction (scan always leaves < MAX_FRAME bytes); recover
                // anyway rather than panic.
                self.drop_front(1);
                return self.push_slow(byte);
            }
        }
        self.len += 1;
        if self.len < self.need {
            return None;
        }
        self.scan()
    }

    /// Tells the decoder the line has been silent for the idle timeout: a partial frame is
    /// reported as [`DecodeError::Truncated`]. Call [`poll`](Self::poll) afterwards until `None`.
    pub fn idle(&mut self) -> Option<Result<RawFrame, DecodeError>> {
        self.idle = true;
        self.scan()
    }

    /// Reports further events revealed by the last input, if any.
    pub fn poll(&mut self) -> Option<Result<RawFrame, DecodeError>> {
        if self.idle || self.len >= self.need {
            self.scan()
        } else {
            None
        }
    }

    /// Feeds a slice and iterates over every event (convenient for traces and tests).
    pub fn events<'a>(&'a mut self, bytes: &'a [u8]) -> RawEvents<'a> {
        RawEvents {
            dec: self,
            bytes,
            pending: false,
        }
    }

    fn drop_front(&mut self, n: usize) {
        self.len = self.len.min(MAX_FRAME);
        let n = n.min(self.len);
        self.buf.copy_within(n..self.len, 0);
        self.len -= n;
        self.base += n as u64;
        self.need = 0;
    }

    fn error(&mut self, e: DecodeError, span_len: usize) -> Option<Result<RawFrame, DecodeError>> {
        self.last_span = Span {
            start: self.base,
            len: span_len,
        };
        self.stats.errors += 1;
        // Rescan from the byte after the failed SYNC0.
        self.drop_front(1);
        Some(Err(e))
    }

    fn wait(&mut self, need: usize) -> Option<Result<RawFrame, DecodeError>> {
        self.need = need;
        None
    }

    fn scan(&mut self) -> Option<Result<RawFrame, DecodeError>> {
        loop {
            let data = match self.buf.get(..self.len) {
                Some(d) => d,
                None => {
                    self.len = 0;
                    return self.wait(1);
                }
            };
            let (b0, b1) = match data {
                [] => {
                    self.idle = false;
                    return self.wait(1);
                }
                [b0] => {
                    if *b0 == SYNC0 {
                        if self.idle {
                            // A lone sync byte followed by silence is noise: drop it silently.
                            self.drop_front(1);
                            continue;
                        }
                        return self.wait(2);
                    }
                    (*b0, 0)
                }
                [b0, b1, ..] => (*b0, *b1),
            };
            if b0 != SYNC0 {
                let skip = data
                    .iter()
                    .skip(1)
                    .position(|&b| b == SYNC0)
                    .map_or(data.len(), |p| p + 1);
                self.stats.skipped += skip as u64;
                self.drop_front(skip);
                continue;
            }
            if b1 & 0xF0 != SYNC1_BASE {
                self.stats.skipped += 1;
                self.drop_front(1);
                continue;
            }
            let version = b1 & 0x0F;
            if !SUPPORTED_VERSIONS.contains(&version) {
                return self.error(DecodeError::UnsupportedVersion { version }, 2);
            }
            let Some(&len_byte) = data.get(5) else {
                if self.idle {
                    let got = data.len();
                    return self.error(
                        DecodeError::Truncated {
                            expected: None,
                            got,
                        },
                        got,
                    );
                }
                return self.wait(HEADER_LEN);
            };
            let plen = len_byte as usize;
            if plen > MAX_PAYLOAD {
                return self.error(DecodeError::TooLong { len: len_byte }, HEADER_LEN);
            }
            let total = OVERHEAD + plen;
            let Some(frame) = data.get(..total) else {
                if self.idle {
                    let got = data.len();
                    return self.error(
                        DecodeError::Truncated {
                            expected: Some(total),
                            got,
                        },
                        got,
                    );
                }
                return self.wait(total);
            };
            let (content, crc_bytes) = frame.split_at(HEADER_LEN + plen);
            let received = u16::from_be_bytes([
                crc_bytes.first().copied().unwrap_or(0),
                crc_bytes.get(1).copied().unwrap_or(0),
            ]);
            let computed = crc16(content);
            if computed != received {
                // A valid sync inside the frame means another frame started before this one
                // was complete (collision, or a sender that gave up mid-frame).
                let inner = frame
                    .windows(2)
                    .skip(2)
                    .position(|w| {
                        w.first() == Some(&SYNC0)
                            && w.get(1)
                                .is_some_and(|&b| SUPPORTED_VERSIONS.contains(&(b ^ SYNC1_BASE)))
                    })
                    .map(|p| p + 2);
                let e = match inner {
                    Some(got) => DecodeError::Truncated {
                        expected: Some(total),
                        got,
                    },
                    None => DecodeError::BadCrc { computed, received },
                };
                return self.error(e, total);
            }
            let header = RawHeader {
                version,
                dst: content.get(2).copied().unwrap_or(0),
                src: content.get(3).copied().unwrap_or(0),
                instruction: content.get(4).copied().unwrap_or(0),
                len: len_byte,
            };
            let payload =
                Vec::from_slice(content.get(HEADER_LEN..).unwrap_or(&[])).unwrap_or_default();
            let span = Span {
                start: self.base,
                len: total,
            };
            self.last_span = span;
            self.stats.frames += 1;
            self.drop_front(total);
            return Some(Ok(RawFrame {
                header,
                payload,
                crc: received,
                span,
            }));
        }
    }
}

/// Iterator returned by [`FrameDecoder::events`].
pub struct RawEvents<'a> {
    dec: &'a mut FrameDecoder,
    bytes: &'a [u8],
    pending: bool,
}

impl Iterator for RawEvents<'_> {
    type Item = Result<RawFrame, DecodeError>;
    fn next(&mut self) -> Option<Self::Item> {
        if self.pending {
            if let Some(e) = self.dec.poll() {
                return Some(e);
            }
            self.pending = false;
        }
        while let Some((&b, rest)) = self.bytes.split_first() {
            self.bytes = rest;
            if let Some(e) = self.dec.push(b) {
                self.pending = true;
                return Some(e);
            }
        }
        None
    }
}
