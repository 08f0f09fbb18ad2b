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
use stream_core::{Framing, FramingError, StreamDecoder, Sync};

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

/// The CRC's polynomial.
const CRC_POLY: u16 = 0x1021;

/// One nibble's CRC step, for every nibble (32 bytes of flash).
static CRC_NIBBLES: [u16; 16] = {
    let mut t = [0u16; 16];
    let mut i = 0;
    while i < 16 {
        let mut c = (i as u16) << 12;
        let mut k = 0;
        while k < 4 {
            c = if c & 0x8000 != 0 {
                (c << 1) ^ CRC_POLY
            } else {
                c << 1
            };
            k += 1;
        }
        t[i] = c;
        i += 1;
    }
    t
};

/// The CRC with a 16-entry table: what the boards run (32 bytes of table instead of 512, two
/// lookups per byte; a 128-byte frame is a few thousand cycles, under 1 % of its bus time).
pub fn crc16_nibble(bytes: &[u8]) -> u16 {
    let mut crc = 0xFFFFu16;
    for &b in bytes {
        crc = (crc << 4) ^ CRC_NIBBLES[usize::from((crc >> 12) ^ u16::from(b >> 4)) & 0xF];
        crc = (crc << 4) ^ CRC_NIBBLES[usize::from((crc >> 12) ^ u16::from(b & 0xF)) & 0xF];
    }
    crc
}

/// The CRC's byte table and its slice-by-8 extensions: `[j][x]` is byte `x` followed by `j`
/// zero bytes (4 KB: 64-bit hosts only).
#[cfg(target_pointer_width = "64")]
static CRC_SLICE8: [[u16; 256]; 8] = {
    let mut t = [[0u16; 256]; 8];
    let mut i = 0;
    while i < 256 {
        let mut c = (i as u16) << 8;
        let mut k = 0;
        while k < 8 {
            c = if c & 0x8000 != 0 {
                (c << 1) ^ CRC_POLY
            } else {
                c << 1
            };
            k += 1;
        }
        t[0][i] = c;
        i += 1;
    }
    let mut j = 1;
    while j < 8 {
        let mut i = 0;
        while i < 256 {
            let prev = t[j - 1][i];
            t[j][i] = (prev << 8) ^ t[0][(prev >> 8) as usize];
            i += 1;
        }
        j += 1;
    }
    t
};

/// The CRC eight bytes at a time (the rig's trace decoder and tap, on 64-bit hosts).
#[cfg(target_pointer_width = "64")]
fn crc16_slice8(bytes: &[u8]) -> u16 {
    let t = &CRC_SLICE8;
    let mut crc = 0xFFFFu16;
    let mut chunks = bytes.chunks_exact(8);
    for c in &mut chunks {
        let [b0, b1, b2, b3, b4, b5, b6, b7]: [u8; 8] = c.try_into().unwrap_or([0; 8]);
        let [h, l] = crc.to_be_bytes();
        crc = t[7][usize::from(b0 ^ h)]
            ^ t[6][usize::from(b1 ^ l)]
            ^ t[5][usize::from(b2)]
            ^ t[4][usize::from(b3)]
            ^ t[3][usize::from(b4)]
            ^ t[2][usize::from(b5)]
            ^ t[1][usize::from(b6)]
            ^ t[0][usize::from(b7)];
    }
    for &b in chunks.remainder() {
        crc = (crc << 8) ^ t[0][usize::from((crc >> 8) as u8 ^ b)];
    }
    crc
}

/// Computes the frame CRC over `bytes` (sync to end of payload): slice-by-8 on 64-bit
/// hosts, [`crc16_nibble`] (32 bytes of table) on the boards.
#[inline]
pub fn crc16(bytes: &[u8]) -> u16 {
    #[cfg(target_pointer_width = "64")]
    return crc16_slice8(bytes);
    #[cfg(not(target_pointer_width = "64"))]
    return crc16_nibble(bytes);
}

/// The second sync byte for `version`.
pub const fn sync1(version: u8) -> u8 {
    SYNC1_BASE | (version & 0x0F)
}

pub use stream_core::{Span, Stats};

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
    if let Some(l) = frame.get_mut(5) {
        *l = len as u8;
    }
    let content = HEADER_LEN + len;
    let crc = crc16(frame.get(..content).unwrap_or(&[])).to_be_bytes();
    for (d, s) in frame.iter_mut().skip(content).zip(crc) {
        *d = s;
    }
    Ok(total)
}

/// The bus framing, as the shared resync core ([`stream_core`]) sees it.
#[derive(Debug, Clone, Copy)]
pub struct BusFraming;

impl Framing for BusFraming {
    type Error = DecodeError;
    const SYNC0: u8 = SYNC0;
    const HEADER_LEN: usize = HEADER_LEN;
    const LEN_MIN: u8 = 0;
    const LEN_MAX: u8 = MAX_PAYLOAD as u8;
    const LEN_EXTRA: usize = OVERHEAD;
    // An unsupported version is reported as soon as the two sync bytes are in.
    const PARTIAL_WAIT: usize = 2;

    #[inline]
    fn sync(data: &[u8]) -> Sync {
        match data.get(1) {
            None => Sync::Partial,
            Some(&b1) if b1 & 0xF0 != SYNC1_BASE => Sync::Invalid,
            Some(&b1) if SUPPORTED_VERSIONS.contains(&(b1 & 0x0F)) => Sync::Valid,
            Some(&b1) => Sync::Version(b1 & 0x0F),
        }
    }

    #[inline]
    fn resync_point([b0, b1]: [u8; 2]) -> bool {
        b0 == SYNC0 && SUPPORTED_VERSIONS.contains(&(b1 ^ SYNC1_BASE))
    }

    #[inline]
    fn verify(frame: &[u8]) -> Result<(), (u32, u32)> {
        let (content, crc_bytes) = frame.split_at(frame.len().saturating_sub(CRC_LEN));
        let received = u16::from_be_bytes([
            crc_bytes.first().copied().unwrap_or(0),
            crc_bytes.get(1).copied().unwrap_or(0),
        ]);
        let computed = crc16(content);
        if computed == received {
            Ok(())
        } else {
            Err((computed.into(), received.into()))
        }
    }
}

impl From<FramingError> for DecodeError {
    #[inline]
    fn from(e: FramingError) -> Self {
        match e {
            // Both come from `BusFraming::verify`: 16-bit values.
            FramingError::Checksum { computed, received } => DecodeError::BadCrc {
                computed: computed as u16,
                received: received as u16,
            },
            FramingError::Length { len } => DecodeError::TooLong { len },
            FramingError::Truncated { expected, got } => DecodeError::Truncated { expected, got },
            FramingError::Version { version } => DecodeError::UnsupportedVersion { version },
        }
    }
}

/// A frame whose sync, length and CRC are valid, borrowed from the decoder's buffer (valid
/// until the next call to the decoder): what [`FrameDecoder::push`] returns, without a copy.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RawFrameRef<'a>(pub stream_core::Frame<'a, BusFraming>);

impl<'a> RawFrameRef<'a> {
    /// The header.
    #[inline]
    pub fn header(&self) -> RawHeader {
        let f = &self.0;
        RawHeader {
            version: f.byte(1) & 0x0F,
            dst: f.byte(2),
            src: f.byte(3),
            instruction: f.byte(4),
            len: f.byte(5),
        }
    }

    /// The payload bytes.
    #[inline]
    pub fn payload(&self) -> &'a [u8] {
        let body = self.0.body();
        body.get(..body.len().saturating_sub(CRC_LEN))
            .unwrap_or(&[])
    }

    /// The received CRC.
    #[inline]
    pub fn crc(&self) -> u16 {
        let n = self.0.bytes().len();
        u16::from_be_bytes([self.0.byte(n - CRC_LEN), self.0.byte(n - 1)])
    }

    /// The whole frame on the wire.
    #[inline]
    pub fn bytes(&self) -> &'a [u8] {
        self.0.bytes()
    }

    /// Where the frame was in the input stream.
    #[inline]
    pub fn span(&self) -> Span {
        self.0.span()
    }

    /// An owned copy.
    pub fn to_owned(&self) -> RawFrame {
        RawFrame {
            header: self.header(),
            payload: Vec::from_slice(self.payload()).unwrap_or_default(),
            crc: self.crc(),
            span: self.span(),
        }
    }
}

impl From<RawFrameRef<'_>> for RawFrame {
    fn from(r: RawFrameRef<'_>) -> RawFrame {
        r.to_owned()
    }
}

/// Streaming frame decoder: feed it one byte at a time (e.g. from the UART RX interrupt).
///
/// It holds at most one frame (128 bytes). It hunts for `A5 5v`, reads the header, waits for
/// `LEN` payload bytes and the CRC, then reports a [`RawFrameRef`] (borrowed from its buffer)
/// or a [`DecodeError`]. After an error it rescans from the byte after the failed sync, so a
/// good frame that starts inside garbage (or inside a frame broken by a collision) is still
/// found. The resync logic is the shared [`stream_core::StreamDecoder`] over [`BusFraming`].
///
/// Because of that rescan, one input byte can reveal more than one event: after any event,
/// call [`poll`](Self::poll) until it returns `None` (or use [`feed`](Self::feed) or
/// [`events`](Self::events)). Nothing is lost if you don't, events are only delayed to the
/// next `push`.
#[derive(Clone, Default)]
pub struct FrameDecoder {
    core: StreamDecoder<BusFraming, MAX_FRAME>,
}

impl fmt::Debug for FrameDecoder {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("FrameDecoder")
            .field("buffered", &self.buffered())
            .field("base", &self.core.stream_offset())
            .field("stats", &self.stats())
            .finish()
    }
}

type RawEvent<'a> = Result<RawFrameRef<'a>, DecodeError>;

#[inline(always)]
fn wrap(e: stream_core::Event<'_, BusFraming>) -> RawEvent<'_> {
    e.map(RawFrameRef)
}

impl FrameDecoder {
    /// A decoder at stream offset 0.
    pub const fn new() -> Self {
        FrameDecoder {
            core: StreamDecoder::new(),
        }
    }

    /// The shared core.
    pub fn core(&self) -> &StreamDecoder<BusFraming, MAX_FRAME> {
        &self.core
    }

    pub(crate) fn core_mut(&mut self) -> &mut StreamDecoder<BusFraming, MAX_FRAME> {
        &mut self.core
    }

    /// Forgets any partial frame (the stream offset keeps counting).
    pub fn reset(&mut self) {
        self.core.reset()
    }

    /// Bytes currently buffered (a partial frame, or bytes awaiting a rescan).
    pub fn buffered(&self) -> &[u8] {
        self.core.buffered()
    }

    /// Stream offset of the next byte to be pushed.
    pub fn stream_offset(&self) -> u64 {
        self.core.stream_offset()
    }

    /// Span of the last reported frame or error.
    pub fn last_span(&self) -> Span {
        self.core.last_span()
    }

    /// Counters.
    pub fn stats(&self) -> Stats {
        self.core.stats()
    }

    /// Feeds one received byte.
    #[inline(always)]
    pub fn push(&mut self, byte: u8) -> Option<RawEvent<'_>> {
        self.core.push(byte).map(wrap)
    }

    /// Tells the decoder the line has been silent for the idle timeout: a partial frame is
    /// reported as [`DecodeError::Truncated`]. Call [`poll`](Self::poll) afterwards until `None`.
    pub fn idle(&mut self) -> Option<RawEvent<'_>> {
        self.core.idle().map(wrap)
    }

    /// Reports further events revealed by the last input, if any.
    #[inline(always)]
    pub fn poll(&mut self) -> Option<RawEvent<'_>> {
        self.core.poll().map(wrap)
    }

    /// Feeds a slice and calls `f` for every event (borrowed frames, no copy).
    #[inline]
    pub fn feed(&mut self, bytes: &[u8], mut f: impl FnMut(RawEvent<'_>)) {
        self.core.feed(bytes, |e| f(wrap(e)))
    }

    /// [`feed`](Self::feed), then the line goes idle.
    pub fn feed_all(&mut self, bytes: &[u8], mut f: impl FnMut(RawEvent<'_>)) {
        self.core.feed_all(bytes, |e| f(wrap(e)))
    }

    /// Feeds a slice and iterates over every event, as owned [`RawFrame`]s (convenient for
    /// traces and tests; [`feed`](Self::feed) does not copy).
    pub fn events<'a>(&'a mut self, bytes: &'a [u8]) -> RawEvents<'a> {
        RawEvents {
            inner: self.core.events(bytes, |f| Ok(RawFrameRef(f).to_owned())),
        }
    }
}

/// Iterator returned by [`FrameDecoder::events`].
pub struct RawEvents<'a> {
    inner: stream_core::Events<'a, BusFraming, MAX_FRAME, RawFrame>,
}

impl Iterator for RawEvents<'_> {
    type Item = Result<RawFrame, DecodeError>;
    #[inline]
    fn next(&mut self) -> Option<Self::Item> {
        self.inner.next()
    }
}
