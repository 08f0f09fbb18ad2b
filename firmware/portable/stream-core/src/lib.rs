//! # The streaming resync core of the robot's wire codecs
//!
//! The bus protocol (`bus-protocol`) and Dynamixel 1.0 (`dynamixel`) frame their messages the
//! same way: sync bytes, a fixed header whose last byte gives the frame length, a body and a
//! checksum. Their decoders therefore share one skeleton, written once here:
//!
//! - hunt for the first sync byte (the fast path: one compare per garbage byte);
//! - check the rest of the sync (and a version, if the framing has one);
//! - read the header, validate the length byte, wait for the whole frame;
//! - verify the checksum; on failure, tell a frame cut short by a new one (a valid sync
//!   inside it) from a corrupted one;
//! - after any error, **rescan from the byte after the failed sync**, so a good frame that
//!   starts inside garbage, or inside a frame broken by a collision, is still found;
//! - [`idle`](StreamDecoder::idle): the line went silent, report a partial frame as truncated;
//! - [`poll`](StreamDecoder::poll): one input byte can reveal more than one event (the rescan),
//!   so after any event call `poll` until it returns `None`. Nothing is lost if you don't:
//!   events are only delayed to the next `push`.
//!
//! A codec describes its wire format with a small [`Framing`] implementation (the model is
//! defmt's `decoder/src/stream/`: one small trait, one implementation per format) and keeps
//! its own typed layer on top. Frames are returned **borrowed** from the decoder's buffer
//! ([`Frame`]): nothing is copied per frame; the borrow ends at the next call.
//!
//! Everything is `no_std`, allocation-free and panic-free on any input.
//!
//! ```
//! use stream_core::{Framing, FramingError, StreamDecoder, Sync};
//!
//! /// A toy format: `7E LEN body… SUM` with SUM = Σ body (wrapping).
//! struct Toy;
//! impl Framing for Toy {
//!     type Error = FramingError;
//!     const SYNC0: u8 = 0x7E;
//!     const HEADER_LEN: usize = 2;
//!     const LEN_MIN: u8 = 0;
//!     const LEN_MAX: u8 = 8;
//!     const LEN_EXTRA: usize = 3;
//!     fn sync(_: &[u8]) -> Sync { Sync::Valid }
//!     fn resync_point(pair: [u8; 2]) -> bool { pair[0] == 0x7E }
//!     fn verify(frame: &[u8]) -> Result<(), (u32, u32)> {
//!         let (body, sum) = frame.split_at(frame.len() - 1);
//!         let computed = body[2..].iter().fold(0u8, |a, &b| a.wrapping_add(b));
//!         if computed == sum[0] { Ok(()) } else { Err((computed.into(), sum[0].into())) }
//!     }
//! }
//!
//! let mut dec = StreamDecoder::<Toy, 16>::new();
//! let mut got = Vec::new();
//! dec.feed(&[0x00, 0x7E, 2, 1, 2, 3, 0x55], |e| got.push(e.map(|f| f.body().to_vec())));
//! assert_eq!(got, vec![Ok(vec![1, 2, 3])]); // the body: after the header, checksum included
//! assert_eq!(dec.stats().skipped, 2);
//! ```
#![no_std]
#![warn(missing_docs)]

#[cfg(any(test, feature = "testkit"))]
extern crate std;

#[cfg(feature = "testkit")]
pub mod testkit;

use core::fmt;
use core::marker::PhantomData;

/// What the bytes at a candidate frame start say about the sync (see [`Framing::sync`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Sync {
    /// Too few bytes to decide; they are a prefix of a valid sync. On an idle line such a
    /// prefix is noise and is dropped silently.
    Partial,
    /// Not a sync: skip one byte and hunt again (counted in [`Stats::skipped`]).
    Invalid,
    /// A sync of a version this decoder cannot decode: reported as
    /// [`FramingError::Version`] (span: the two sync bytes), then the rescan goes on.
    Version(u8),
    /// A valid sync: read the header.
    Valid,
}

/// A wire format, as the resync core sees it.
///
/// Layout: `HEADER_LEN` header bytes starting with the sync bytes and ending with the length
/// byte, then the rest of the frame; the whole frame is `length byte + LEN_EXTRA` bytes.
pub trait Framing {
    /// The codec's decode error; framing errors convert into it.
    type Error: From<FramingError>;
    /// The first sync byte: what the hunt looks for.
    const SYNC0: u8;
    /// Header length, sync included; its last byte is the length byte.
    const HEADER_LEN: usize;
    /// Smallest valid length byte.
    const LEN_MIN: u8;
    /// Largest valid length byte.
    const LEN_MAX: u8;
    /// Frame length = length byte + `LEN_EXTRA`.
    const LEN_EXTRA: usize;
    /// Largest frame: what the decoder's buffer must hold.
    const MAX_FRAME: usize = Self::LEN_MAX as usize + Self::LEN_EXTRA;
    /// How many bytes a partial sync waits for before the next look. Nothing can be reported
    /// before the header is complete unless the sync itself can be rejected
    /// ([`Sync::Version`]): such a framing sets its sync length, so the error comes as soon
    /// as the sync is complete. Waiting longer only saves scans.
    const PARTIAL_WAIT: usize = Self::HEADER_LEN;

    /// Judges the sync at the start of `data` (`data[0] == SYNC0`, `data` may be short).
    fn sync(data: &[u8]) -> Sync;
    /// `true` if a frame may start at `pair` (two bytes inside a frame whose checksum
    /// failed): the frame is then reported as truncated by a new one, not as corrupted.
    fn resync_point(pair: [u8; 2]) -> bool;
    /// Checks the checksum of a complete frame; `Err((computed, received))` if it fails
    /// (checksums of any width up to 32 bits).
    fn verify(frame: &[u8]) -> Result<(), (u32, u32)>;
}

/// The errors the resync core finds; each codec converts them into its own error type.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FramingError {
    /// The checksum does not match.
    Checksum {
        /// Checksum computed over the received bytes.
        computed: u32,
        /// Checksum received.
        received: u32,
    },
    /// The length byte is outside `LEN_MIN..=LEN_MAX`.
    Length {
        /// The length byte.
        len: u8,
    },
    /// The frame ended early: the line went idle, or a new frame started inside it.
    Truncated {
        /// Frame length announced by the header, if the header was complete.
        expected: Option<usize>,
        /// Bytes received before the cut.
        got: usize,
    },
    /// The sync carries a version the framing cannot decode.
    Version {
        /// The version.
        version: u8,
    },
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

/// Decoder statistics.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct Stats {
    /// Frames with a valid checksum.
    pub frames: u32,
    /// Errors reported.
    pub errors: u32,
    /// Bytes skipped while hunting for a sync.
    pub skipped: u64,
}

/// A frame whose sync, length and checksum are valid, borrowed from the decoder's buffer.
pub struct Frame<'a, F> {
    bytes: &'a [u8],
    span: Span,
    _framing: PhantomData<fn() -> F>,
}

impl<F> Clone for Frame<'_, F> {
    fn clone(&self) -> Self {
        *self
    }
}
impl<F> Copy for Frame<'_, F> {}

impl<F> fmt::Debug for Frame<'_, F> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("Frame")
            .field("bytes", &self.bytes)
            .field("span", &self.span)
            .finish()
    }
}

impl<F> PartialEq for Frame<'_, F> {
    fn eq(&self, other: &Self) -> bool {
        self.bytes == other.bytes && self.span == other.span
    }
}
impl<F> Eq for Frame<'_, F> {}

impl<'a, F: Framing> Frame<'a, F> {
    /// The whole frame, sync to checksum.
    #[inline(always)]
    pub fn bytes(&self) -> &'a [u8] {
        self.bytes
    }

    /// The header (sync to length byte).
    #[inline(always)]
    pub fn header(&self) -> &'a [u8] {
        self.bytes.get(..F::HEADER_LEN).unwrap_or(&[])
    }

    /// Everything after the header, checksum included.
    #[inline(always)]
    pub fn body(&self) -> &'a [u8] {
        self.bytes.get(F::HEADER_LEN..).unwrap_or(&[])
    }

    /// The byte at `i` (0 past the end, which a valid frame never reaches for header bytes).
    #[inline(always)]
    pub fn byte(&self, i: usize) -> u8 {
        self.bytes.get(i).copied().unwrap_or(0)
    }

    /// Where the frame was in the input stream.
    #[inline(always)]
    pub fn span(&self) -> Span {
        self.span
    }
}

/// A framing as one non-generic value: the slow path (scan, errors, compaction) is compiled
/// once however many framings an image decodes (a board with both codecs carries one copy).
struct Params {
    sync0: u8,
    header_len: usize,
    len_min: u8,
    len_max: u8,
    len_extra: usize,
    partial_wait: usize,
    sync: fn(&[u8]) -> Sync,
    resync_point: fn([u8; 2]) -> bool,
    verify: Verify,
}

/// [`Framing::verify`].
type Verify = fn(&[u8]) -> Result<(), (u32, u32)>;

/// What the slow path reports: a frame at `buf[at..at + len]`, or an error.
type RawEvent = Result<(usize, usize), FramingError>;

/// The decoder's state apart from its buffer.
#[derive(Clone, Copy)]
struct State {
    /// Live bytes are `buf[start..end]`; both are 0 when nothing is buffered.
    start: usize,
    end: usize,
    /// `scan` cannot decide anything before `end` reaches `need` (an index into `buf`);
    /// 0 = a scan is pending.
    need: usize,
    /// Stream offset of `buf[start]`.
    base: u64,
    idle: bool,
    last_span: Span,
    stats: Stats,
    /// The frame the last step returned (`buf[at..at + len]`), until the next step.
    last_frame: Option<(usize, usize)>,
}

/// The streaming decoder: feed it one byte at a time (e.g. from a UART RX interrupt), or a
/// slice with [`feed`](Self::feed). `N` is the buffer size, at least [`Framing::MAX_FRAME`].
pub struct StreamDecoder<F, const N: usize> {
    buf: [u8; N],
    st: State,
    _framing: PhantomData<fn() -> F>,
}

impl<F, const N: usize> Clone for StreamDecoder<F, N> {
    fn clone(&self) -> Self {
        StreamDecoder {
            buf: self.buf,
            st: self.st,
            _framing: PhantomData,
        }
    }
}

impl<F: Framing, const N: usize> Default for StreamDecoder<F, N> {
    fn default() -> Self {
        Self::new()
    }
}

impl<F: Framing, const N: usize> fmt::Debug for StreamDecoder<F, N> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("StreamDecoder")
            .field("buffered", &self.buffered())
            .field("base", &self.st.base)
            .field("stats", &self.st.stats)
            .finish()
    }
}

/// What a decoder is told (see [`StreamDecoder::step`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Input {
    /// A received byte that [`StreamDecoder::push_fast`] did not take.
    Byte(u8),
    /// The line went idle ([`StreamDecoder::idle`]).
    Idle,
    /// Further events of the last input ([`StreamDecoder::poll`]).
    Poll,
}

/// What the decoder reports for one event.
pub type Event<'a, F> = Result<Frame<'a, F>, <F as Framing>::Error>;

impl<F: Framing, const N: usize> StreamDecoder<F, N> {
    const BUFFER_FITS: () = assert!(
        N >= F::MAX_FRAME && F::HEADER_LEN >= 2 && F::MAX_FRAME >= F::HEADER_LEN,
        "the buffer must hold the largest frame, and a header holds the sync"
    );

    const PARAMS: Params = Params {
        sync0: F::SYNC0,
        header_len: F::HEADER_LEN,
        len_min: F::LEN_MIN,
        len_max: F::LEN_MAX,
        len_extra: F::LEN_EXTRA,
        partial_wait: F::PARTIAL_WAIT,
        sync: F::sync,
        resync_point: F::resync_point,
        verify: F::verify,
    };

    /// A decoder at stream offset 0.
    // Boards: out of line, so that a decoder built at run time is written where it goes (one
    // call), not built in a temporary and copied.
    #[cfg_attr(not(target_pointer_width = "64"), inline(never))]
    pub const fn new() -> Self {
        #[allow(clippy::let_unit_value)]
        let () = Self::BUFFER_FITS;
        StreamDecoder {
            buf: [0; N],
            st: State {
                start: 0,
                end: 0,
                need: 1,
                base: 0,
                idle: false,
                last_span: Span { start: 0, len: 0 },
                stats: Stats {
                    frames: 0,
                    errors: 0,
                    skipped: 0,
                },
                last_frame: None,
            },
            _framing: PhantomData,
        }
    }

    /// Forgets any partial frame (the stream offset keeps counting).
    pub fn reset(&mut self) {
        self.st.reset();
    }

    /// Bytes currently buffered (a partial frame, or bytes awaiting a rescan).
    pub fn buffered(&self) -> &[u8] {
        self.buf.get(self.st.start..self.st.end).unwrap_or(&[])
    }

    /// Stream offset of the next byte to be pushed.
    pub fn stream_offset(&self) -> u64 {
        self.st.stream_offset()
    }

    /// Span of the last reported frame or error.
    pub fn last_span(&self) -> Span {
        self.st.last_span
    }

    /// The frame just reported is not one: the typed layer refused what its header or body
    /// say (an address no node has, an unknown instruction), so its checksum matched by
    /// chance over garbage, or its sender is broken. It is then counted as an error, not a
    /// frame, and the scan starts again from the byte after its sync, as after any framing
    /// error: a good frame that began inside it is still found. Call it right after the
    /// event, before the next input; otherwise it does nothing.
    pub fn refuse(&mut self) {
        self.st.refuse();
    }

    /// Counters.
    pub fn stats(&self) -> Stats {
        self.st.stats
    }

    #[inline(always)]
    fn out(&self, r: Option<RawEvent>) -> Option<Event<'_, F>> {
        match r? {
            Ok((at, len)) => Some(Ok(Frame {
                bytes: self.buf.get(at..at + len).unwrap_or(&[]),
                span: self.st.last_span,
                _framing: PhantomData,
            })),
            Err(e) => Some(Err(e.into())),
        }
    }

    /// Feeds one received byte.
    #[inline(always)]
    pub fn push(&mut self, byte: u8) -> Option<Event<'_, F>> {
        if self.push_fast(byte) {
            return None;
        }
        self.step(Input::Byte(byte))
    }

    /// The fast paths of [`push`](Self::push) (hunting for a sync, inside a frame), inline and
    /// tiny: `true` if `byte` is taken and there is nothing to report; otherwise nothing is
    /// done and the byte must go to [`step`](Self::step) as [`Input::Byte`]. A typed layer
    /// uses it to keep its own slow path in one place.
    #[inline(always)]
    pub fn push_fast(&mut self, byte: u8) -> bool {
        let st = &mut self.st;
        if st.end == 0 {
            if byte != F::SYNC0 {
                st.base += 1;
                st.stats.skipped += 1;
                return true;
            }
        } else if st.end + 1 < st.need {
            if let Some(slot) = self.buf.get_mut(st.end) {
                *slot = byte;
                st.end += 1;
                return true;
            }
        }
        false
    }

    /// Tells the decoder the line has been silent for the idle timeout: a partial frame is
    /// reported as [`FramingError::Truncated`]. Call [`poll`](Self::poll) afterwards until
    /// `None`.
    pub fn idle(&mut self) -> Option<Event<'_, F>> {
        self.step(Input::Idle)
    }

    /// Reports further events revealed by the last input, if any.
    #[inline]
    pub fn poll(&mut self) -> Option<Event<'_, F>> {
        // Hosts: the check inline, the call only when due (callers poll after every byte).
        // Boards: `step` checks (flash).
        if cfg!(target_pointer_width = "64") && !self.poll_due() {
            return None;
        }
        self.step(Input::Poll)
    }

    /// `false` if [`poll`](Self::poll) has nothing to report: a check a typed layer can inline
    /// before it calls [`step`](Self::step) with [`Input::Poll`].
    #[inline(always)]
    pub fn poll_due(&self) -> bool {
        self.st.idle || self.st.end >= self.st.need
    }

    /// The slow path of [`push`](Self::push) (after [`push_fast`](Self::push_fast) declined
    /// the byte), [`idle`](Self::idle) and [`poll`](Self::poll), in one function: a typed layer
    /// that calls only this (and `push_fast`) converts events in one place.
    // Hosts: out of line, the shared slow path inlined in it (direct calls to the framing's
    // functions). Boards: the shared slow path is out of line, this glue is inlined.
    #[cfg_attr(target_pointer_width = "64", inline(never))]
    #[cfg_attr(not(target_pointer_width = "64"), inline)]
    pub fn step(&mut self, input: Input) -> Option<Event<'_, F>> {
        let r = self.st.step(&mut self.buf, input, &Self::PARAMS);
        self.out(r)
    }

    /// Feeds a slice and calls `f` for every event.
    #[inline]
    pub fn feed(&mut self, bytes: &[u8], mut f: impl FnMut(Event<'_, F>)) {
        for &b in bytes {
            if let Some(e) = self.push(b) {
                f(e);
                while let Some(e) = self.poll() {
                    f(e);
                }
            }
        }
    }

    /// [`feed`](Self::feed), then the line goes idle: every event of a complete burst.
    pub fn feed_all(&mut self, bytes: &[u8], mut f: impl FnMut(Event<'_, F>)) {
        self.feed(bytes, &mut f);
        while let Some(e) = self.idle() {
            f(e);
            while let Some(e) = self.poll() {
                f(e);
            }
        }
    }

    /// Feeds a slice and iterates over every event, each turned into an owned value by `map`
    /// (a lending iterator cannot hand out borrowed frames).
    pub fn events<'a, T>(
        &'a mut self,
        bytes: &'a [u8],
        map: fn(Frame<'_, F>) -> Result<T, F::Error>,
    ) -> Events<'a, F, N, T> {
        Events {
            dec: self,
            bytes,
            pending: false,
            map,
            refusing: false,
        }
    }

    /// [`events`](Self::events) for a typed layer: a frame `map` refuses is not one, and is
    /// rescanned from the byte after its sync ([`refuse`](Self::refuse)).
    pub fn typed_events<'a, T>(
        &'a mut self,
        bytes: &'a [u8],
        map: fn(Frame<'_, F>) -> Result<T, F::Error>,
    ) -> Events<'a, F, N, T> {
        Events {
            refusing: true,
            ..self.events(bytes, map)
        }
    }
}

impl State {
    fn reset(&mut self) {
        self.last_frame = None;
        self.base = self.stream_offset();
        self.start = 0;
        self.end = 0;
        self.need = 1;
        self.idle = false;
    }

    fn stream_offset(&self) -> u64 {
        self.base + self.end.saturating_sub(self.start) as u64
    }

    // On the boards the slow path is one shared copy (flash); on 64-bit hosts it is inlined
    // into each framing's out-of-line `step`, where the framing's functions become direct
    // calls (speed).
    #[cfg_attr(target_pointer_width = "64", inline(always))]
    #[cfg_attr(not(target_pointer_width = "64"), inline(never))]
    fn step(&mut self, buf: &mut [u8], input: Input, p: &Params) -> Option<RawEvent> {
        self.last_frame = None;
        match input {
            Input::Byte(byte) => self.push_slow(buf, byte, p),
            Input::Idle => {
                self.idle = true;
                self.scan(buf, p)
            }
            Input::Poll if self.idle || self.end >= self.need => self.scan(buf, p),
            Input::Poll => None,
        }
    }

    #[inline(always)]
    fn push_slow(&mut self, buf: &mut [u8], byte: u8, p: &Params) -> Option<RawEvent> {
        self.idle = false;
        if self.end >= buf.len() {
            self.compact(buf);
        }
        match buf.get_mut(self.end) {
            Some(slot) => *slot = byte,
            None => {
                // Unreachable by construction (a scan always leaves less than a frame
                // buffered); recover anyway rather than panic: forget the oldest byte.
                self.advance(1);
                self.compact(buf);
                match buf.get_mut(self.end) {
                    Some(slot) => *slot = byte,
                    None => {
                        self.reset();
                        return None;
                    }
                }
            }
        }
        self.end += 1;
        if self.end < self.need {
            return None;
        }
        self.scan(buf, p)
    }

    /// Moves the live bytes to the front of the buffer (rare: only after a rescan found a
    /// frame start deep in the buffer). Copies non-overlapping chunks, so a board links no
    /// `memmove` for it.
    fn compact(&mut self, buf: &mut [u8]) {
        let end = self.end.min(buf.len());
        let start = self.start.min(end);
        if start == 0 {
            return;
        }
        let live = end - start;
        let mut done = 0;
        while done < live {
            let n = (live - done).min(start);
            // buf[done + start..][..n] → buf[done..][..n]: n <= start, so they do not overlap.
            // (The checked split: no panic path, with its message, on the boards.)
            if let Some((dst, src)) = buf.split_at_mut_checked(done + start) {
                if let (Some(d), Some(s)) = (dst.get_mut(done..done + n), src.get(..n)) {
                    d.copy_from_slice(s);
                }
            }
            done += n;
        }
        self.end = live;
        self.need = self.need.saturating_sub(start);
        self.start = 0;
    }

    /// Drops `n` live bytes; a scan is pending afterwards, unless nothing is left to scan
    /// (then `poll` has nothing to do before the next byte: it returns at once).
    // Boards: one copy for the scan's five callers (flash).
    #[cfg_attr(target_pointer_width = "64", inline)]
    #[cfg_attr(not(target_pointer_width = "64"), inline(never))]
    fn advance(&mut self, n: usize) {
        let live = self.end.saturating_sub(self.start);
        let n = n.min(live);
        self.base += n as u64;
        if n == live {
            self.start = 0;
            self.end = 0;
            self.need = 1;
        } else {
            self.start += n;
            self.need = 0;
        }
    }

    /// See [`StreamDecoder::refuse`]. The frame's bytes are still in the buffer: nothing
    /// was pushed since it was reported.
    fn refuse(&mut self) {
        let Some((at, total)) = self.last_frame.take() else {
            return;
        };
        // A frame is at least a header long, and was counted as one: nothing wraps.
        self.end = self.end.max(at + total);
        self.start = at + 1;
        self.base = self.base.wrapping_sub(total as u64 - 1);
        self.need = 0;
        self.stats.frames = self.stats.frames.wrapping_sub(1);
        self.stats.errors = self.stats.errors.wrapping_add(1);
    }

    #[cfg_attr(target_pointer_width = "64", inline)]
    #[cfg_attr(not(target_pointer_width = "64"), inline(never))]
    fn error(&mut self, e: FramingError, span_len: usize) -> Option<RawEvent> {
        self.last_span = Span {
            start: self.base,
            len: span_len,
        };
        self.stats.errors += 1;
        // Rescan from the byte after the failed sync.
        self.advance(1);
        Some(Err(e))
    }

    /// Nothing to decide before `rel` live bytes are there.
    #[cfg_attr(target_pointer_width = "64", inline)]
    #[cfg_attr(not(target_pointer_width = "64"), inline(never))]
    fn wait(&mut self, buf: &mut [u8], rel: usize) -> Option<RawEvent> {
        if self.start + rel > buf.len() {
            self.compact(buf);
        }
        self.need = self.start + rel;
        None
    }

    // Hosts: inlined into every framing's `step` (its functions become direct calls).
    #[cfg_attr(target_pointer_width = "64", inline(always))]
    #[cfg_attr(not(target_pointer_width = "64"), inline(never))]
    fn scan(&mut self, buf: &mut [u8], p: &Params) -> Option<RawEvent> {
        loop {
            let data = buf.get(self.start..self.end).unwrap_or(&[]);
            let Some(&b0) = data.first() else {
                self.start = 0;
                self.end = 0;
                self.idle = false;
                return self.wait(buf, 1);
            };
            if b0 != p.sync0 {
                // Up to the next candidate sync byte (or everything): hosts with the
                // iterator (speed), boards with a loop (flash).
                #[cfg(target_pointer_width = "64")]
                let skip = data
                    .iter()
                    .skip(1)
                    .position(|&b| b == p.sync0)
                    .map_or(data.len(), |i| i + 1);
                #[cfg(not(target_pointer_width = "64"))]
                let skip = {
                    let mut skip = 1;
                    while data.get(skip).is_some_and(|&b| b != p.sync0) {
                        skip += 1;
                    }
                    skip.min(data.len())
                };
                self.stats.skipped += skip as u64;
                self.advance(skip);
                continue;
            }
            match (p.sync)(data) {
                Sync::Partial => {
                    if self.idle {
                        // A lone (partial) sync followed by silence is noise: drop it silently.
                        self.advance(1);
                        continue;
                    }
                    let got = data.len();
                    return self.wait(buf, (got + 1).max(p.partial_wait));
                }
                Sync::Invalid => {
                    self.stats.skipped += 1;
                    self.advance(1);
                    continue;
                }
                Sync::Version(version) => {
                    return self.error(FramingError::Version { version }, 2);
                }
                Sync::Valid => {}
            }
            let got = data.len();
            let Some(&len_byte) = data.get(p.header_len - 1) else {
                if self.idle {
                    return self.error(
                        FramingError::Truncated {
                            expected: None,
                            got,
                        },
                        got,
                    );
                }
                return self.wait(buf, p.header_len);
            };
            if !(p.len_min..=p.len_max).contains(&len_byte) {
                return self.error(FramingError::Length { len: len_byte }, p.header_len);
            }
            let total = len_byte as usize + p.len_extra;
            let Some(frame) = data.get(..total) else {
                if self.idle {
                    return self.error(
                        FramingError::Truncated {
                            expected: Some(total),
                            got,
                        },
                        got,
                    );
                }
                return self.wait(buf, total);
            };
            if let Err((computed, received)) = (p.verify)(frame) {
                // A frame start inside the frame means another frame began before this one
                // was complete (collision, or a sender that gave up mid-frame).
                let mut inner = None;
                let mut i = 2;
                while let (Some(&b0), Some(&b1)) = (frame.get(i), frame.get(i + 1)) {
                    if (p.resync_point)([b0, b1]) {
                        inner = Some(i);
                        break;
                    }
                    i += 1;
                }
                let e = match inner {
                    Some(got) => FramingError::Truncated {
                        expected: Some(total),
                        got,
                    },
                    None => FramingError::Checksum { computed, received },
                };
                return self.error(e, total);
            }
            self.last_span = Span {
                start: self.base,
                len: total,
            };
            self.stats.frames += 1;
            let at = self.start;
            // The frame stays in the buffer until the next call overwrites it.
            self.advance(total);
            self.last_frame = Some((at, total));
            return Some(Ok((at, total)));
        }
    }
}

/// Iterator returned by [`StreamDecoder::events`].
pub struct Events<'a, F: Framing, const N: usize, T> {
    dec: &'a mut StreamDecoder<F, N>,
    bytes: &'a [u8],
    pending: bool,
    map: fn(Frame<'_, F>) -> Result<T, F::Error>,
    /// A frame `map` refuses is rescanned ([`StreamDecoder::typed_events`]).
    refusing: bool,
}

impl<F: Framing, const N: usize, T> Events<'_, F, N, T> {
    /// The next raw event, mapped.
    fn next_raw(&mut self) -> Option<Result<T, F::Error>> {
        let map = self.map;
        let typed = if self.pending {
            match self.dec.poll() {
                Some(e) => e.map(map),
                None => {
                    self.pending = false;
                    return self.next_raw();
                }
            }
        } else {
            loop {
                let (&b, rest) = self.bytes.split_first()?;
                self.bytes = rest;
                if let Some(e) = self.dec.push(b) {
                    self.pending = true;
                    break e.map(map);
                }
            }
        };
        Some(match typed {
            Ok(Ok(t)) => Ok(t),
            Ok(Err(refused)) => {
                if self.refusing {
                    self.dec.refuse();
                }
                Err(refused)
            }
            Err(e) => Err(e),
        })
    }
}

impl<F: Framing, const N: usize, T> Iterator for Events<'_, F, N, T> {
    type Item = Result<T, F::Error>;

    #[inline]
    fn next(&mut self) -> Option<Self::Item> {
        self.next_raw()
    }
}

#[cfg(test)]
mod tests;
