//! The typed layer: [`Frame`] (addresses + [`Message`]) and the streaming [`Decoder`].

use core::fmt;

use crate::address::Address;
use crate::frame::{
    seal, BusFraming, DecodeError, FrameDecoder, RawFrame, RawFrameRef, RawHeader, Span, Stats,
    HEADER_LEN, MAX_FRAME, SYNC0,
};
use crate::instructions::{Instruction, Message};
use crate::wire::{EncodeError, Writer};
use stream_core::Input;

/// A decoded (or to-be-encoded) frame.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Frame {
    /// Destination (a board or [`Address::BROADCAST`]).
    pub dst: Address,
    /// Source (never broadcast).
    pub src: Address,
    /// The message.
    pub message: Message,
}

impl Frame {
    /// A frame from `src` to `dst`.
    pub fn new(src: Address, dst: Address, message: impl Into<Message>) -> Frame {
        Frame {
            dst,
            src,
            message: message.into(),
        }
    }

    /// Encodes the frame into `out` (at most [`MAX_FRAME`] bytes are needed) and returns its
    /// length.
    pub fn encode(&self, out: &mut [u8]) -> Result<usize, EncodeError> {
        encode(self.src, self.dst, &self.message, out)
    }

    /// Encodes into a fresh buffer.
    pub fn to_bytes(&self) -> Result<heapless::Vec<u8, MAX_FRAME>, EncodeError> {
        let mut buf = [0u8; MAX_FRAME];
        let n = self.encode(&mut buf)?;
        Ok(heapless::Vec::from_slice(buf.get(..n).unwrap_or(&[])).unwrap_or_default())
    }

    /// Types a raw frame: validates addresses, instruction and payload.
    pub fn from_raw(raw: &RawFrame) -> Result<Frame, DecodeError> {
        Frame::from_parts(&raw.header, &raw.payload)
    }

    /// Types a borrowed raw frame (what [`FrameDecoder::push`] returns).
    #[inline]
    pub fn from_ref(raw: &RawFrameRef<'_>) -> Result<Frame, DecodeError> {
        Frame::from_parts(&raw.header(), raw.payload())
    }

    /// Types a header and its payload.
    // Boards: out of line, writing its result where the decoder's caller wants it.
    #[cfg_attr(not(target_pointer_width = "64"), inline(never))]
    pub fn from_parts(header: &RawHeader, payload: &[u8]) -> Result<Frame, DecodeError> {
        let dst = Address::new(header.dst).map_err(|_| DecodeError::InvalidAddress {
            field: "destination",
            value: header.dst,
        })?;
        let src = match Address::new(header.src) {
            Ok(a) if !a.is_broadcast() => a,
            _ => {
                return Err(DecodeError::InvalidAddress {
                    field: "source",
                    value: header.src,
                })
            }
        };
        let instruction =
            Instruction::from_code(header.instruction).ok_or(DecodeError::UnknownInstruction {
                code: header.instruction,
            })?;
        // The message is decoded in place (no copy of the largest variant).
        let mut frame = Frame {
            dst,
            src,
            message: Message::NothingToSend(crate::NothingToSend {}),
        };
        Message::decode_payload_into(instruction, payload, &mut frame.message)
            .map_err(|error| DecodeError::Malformed { instruction, error })?;
        Ok(frame)
    }

    /// Decodes exactly one complete frame from `bytes` (no trailing bytes allowed).
    pub fn decode(bytes: &[u8]) -> Result<Frame, DecodeError> {
        let mut dec = Decoder::new();
        let mut result = None;
        for &b in bytes {
            if let Some(r) = dec.push(b) {
                result = Some(r);
                break;
            }
        }
        match result {
            Some(r) => {
                let f = r?;
                if dec.raw().last_span().len != bytes.len() {
                    return Err(DecodeError::Truncated {
                        expected: Some(dec.raw().last_span().len),
                        got: bytes.len(),
                    });
                }
                Ok(f)
            }
            None => Err(dec
                .idle()
                .and_then(Result::err)
                .unwrap_or(DecodeError::Truncated {
                    expected: None,
                    got: bytes.len(),
                })),
        }
    }
}

impl fmt::Display for Frame {
    /// `IA→ALL MoveServos 1000ms [12→12546 τ0, ...]`.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}→{} {}", self.src, self.dst, self.message)
    }
}

#[cfg(feature = "defmt")]
impl defmt::Format for Frame {
    fn format(&self, f: defmt::Formatter) {
        defmt::write!(f, "{}", defmt::Display2Format(self))
    }
}

/// Encodes `message` from `src` to `dst` into `out`; returns the frame length.
pub fn encode(
    src: Address,
    dst: Address,
    message: &Message,
    out: &mut [u8],
) -> Result<usize, EncodeError> {
    let available = out.len();
    let too_small = EncodeError::BufferTooSmall {
        needed: crate::frame::OVERHEAD,
        available,
    };
    let Some((head, body)) = out.split_at_mut_checked(HEADER_LEN) else {
        return Err(too_small);
    };
    head.copy_from_slice(&[
        SYNC0,
        crate::frame::sync1(crate::frame::VERSION),
        dst.raw(),
        src.raw(),
        message.instruction().code(),
        0,
    ]);
    // Past the end of `out` the writer only counts, so that `seal` reports the full frame
    // size the caller needs (one pass, no second encoding to measure it).
    let len = {
        let mut w = Writer::counting(body);
        message.write_payload(&mut w)?;
        w.len()
    };
    seal(out, len)
}

/// Streaming typed decoder: a [`FrameDecoder`] followed by [`Frame::from_raw`].
///
/// ```
/// use bus_protocol::{Address, Decoder, Frame, Message, Stop};
/// let mut buf = [0u8; bus_protocol::MAX_FRAME];
/// let n = Frame::new(Address::IA, Address::BROADCAST, Stop {}).encode(&mut buf).unwrap();
/// let mut dec = Decoder::new();
/// let mut got = None;
/// for &b in &buf[..n] {
///     if let Some(r) = dec.push(b) {
///         got = Some(r.unwrap());
///     }
/// }
/// assert_eq!(got.unwrap().message, Message::Stop(Stop {}));
/// ```
#[derive(Debug, Clone, Default)]
pub struct Decoder {
    raw: FrameDecoder,
}

impl Decoder {
    /// A decoder at stream offset 0.
    pub const fn new() -> Self {
        Decoder {
            raw: FrameDecoder::new(),
        }
    }

    /// The underlying raw decoder (spans, statistics, buffered bytes).
    pub fn raw(&self) -> &FrameDecoder {
        &self.raw
    }

    /// Forgets any partial frame.
    pub fn reset(&mut self) {
        self.raw.reset()
    }

    /// Span of the last reported frame or error.
    pub fn last_span(&self) -> Span {
        self.raw.last_span()
    }

    /// Counters of the raw layer.
    pub fn stats(&self) -> Stats {
        self.raw.stats()
    }

    /// Feeds one byte; see [`FrameDecoder::push`].
    #[inline]
    pub fn push(&mut self, byte: u8) -> Option<Result<Frame, DecodeError>> {
        if self.raw.core_mut().push_fast(byte) {
            return None;
        }
        self.step(Input::Byte(byte))
    }

    /// The line went idle; see [`FrameDecoder::idle`].
    pub fn idle(&mut self) -> Option<Result<Frame, DecodeError>> {
        self.step(Input::Idle)
    }

    /// Further pending events; see [`FrameDecoder::poll`].
    #[inline]
    pub fn poll(&mut self) -> Option<Result<Frame, DecodeError>> {
        // Hosts: the check inline (callers poll after every byte). Boards: `step` checks.
        if cfg!(target_pointer_width = "64") && !self.raw.core().poll_due() {
            return None;
        }
        self.step(Input::Poll)
    }

    /// Everything but the fast path of `push`: one copy of the typing on the boards.
    #[cfg_attr(target_pointer_width = "64", inline)]
    #[cfg_attr(not(target_pointer_width = "64"), inline(never))]
    fn step(&mut self, input: Input) -> Option<Result<Frame, DecodeError>> {
        let core = self.raw.core_mut();
        Some(match core.step(input)? {
            Ok(f) => match Frame::from_ref(&RawFrameRef(f)) {
                Ok(frame) => Ok(frame),
                Err(e) => {
                    // Not a frame, whatever its CRC says: rescan inside it (see `refuse`).
                    core.refuse();
                    Err(e)
                }
            },
            Err(e) => Err(e),
        })
    }

    /// Feeds a slice and calls `f` for every event.
    #[inline]
    pub fn feed(&mut self, bytes: &[u8], f: impl FnMut(Result<Frame, DecodeError>)) {
        self.events(bytes).for_each(f);
    }

    /// [`feed`](Self::feed), then the line goes idle: every event of a complete burst.
    pub fn feed_all(&mut self, bytes: &[u8], mut f: impl FnMut(Result<Frame, DecodeError>)) {
        self.feed(bytes, &mut f);
        while let Some(e) = self.idle() {
            f(e);
            while let Some(e) = self.poll() {
                f(e);
            }
        }
    }

    /// Feeds a slice and iterates over every event (a frame the typed layer refuses is
    /// rescanned, as in [`step`](Self::step)).
    pub fn events<'a>(&'a mut self, bytes: &'a [u8]) -> Events<'a> {
        Events {
            inner: self
                .raw
                .core_mut()
                .typed_events(bytes, |f| Frame::from_ref(&RawFrameRef(f))),
        }
    }
}

/// Iterator returned by [`Decoder::events`].
pub struct Events<'a> {
    inner: stream_core::Events<'a, BusFraming, MAX_FRAME, Frame>,
}

impl Iterator for Events<'_> {
    type Item = Result<Frame, DecodeError>;
    #[inline]
    fn next(&mut self) -> Option<Self::Item> {
        self.inner.next()
    }
}
