//! The slave's RS485 receiver: bytes in, the IA's frames for this board out; broken frames
//! are counted by kind and dropped, frames for other boards or not from the IA ignored.

use bus_protocol::{Address, DecodeError, Decoder, Frame, MAX_FRAME};

use super::{SlaveStats, NOTHING_TO_SEND_LEN};

/// A valid frame from the IA that this board must act on.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Heard {
    /// The frame.
    pub frame: Frame,
    /// Addressed to this board itself (not broadcast): it is a question to answer.
    pub unicast: bool,
}

/// The receiver of one slave board.
#[derive(Debug, Clone)]
pub struct SlaveRx {
    address: Address,
    decoder: Decoder,
    idle_timeout_us: u32,
    /// When the last bus byte arrived (µs).
    last_rx_us: u64,
    /// The idle check ran since the last bus byte.
    line_quiet: bool,
    /// Counters; the board adds its answers and dropped reports.
    pub stats: SlaveStats,
}

impl SlaveRx {
    /// The receiver of the board at `address`, discarding a partial frame after
    /// `idle_timeout_us` of silence.
    pub fn new(address: Address, idle_timeout_us: u32) -> Self {
        SlaveRx {
            address,
            decoder: Decoder::new(),
            idle_timeout_us,
            last_rx_us: 0,
            line_quiet: true,
            stats: SlaveStats::default(),
        }
    }

    /// This board's address.
    pub fn address(&self) -> Address {
        self.address
    }

    /// Takes one byte received at `now_us`; the first frame for this board it completes. Call
    /// [`next_heard`](Self::next_heard) until `None` for the frames a rescan reveals.
    pub fn byte(&mut self, byte: u8, now_us: u64) -> Option<Heard> {
        self.last_rx_us = now_us;
        self.line_quiet = false;
        let first = self.decoder.push(byte);
        self.sift(first)
    }

    /// Once per silence of the idle timeout since the last byte: the line went idle, a
    /// partial frame is discarded (and a rescan may reveal a whole one). For the periodic
    /// path: calling it early or often is harmless.
    pub fn idle_check(&mut self, now_us: u64) -> Option<Heard> {
        let silent = now_us.saturating_sub(self.last_rx_us);
        if self.line_quiet || silent < u64::from(self.idle_timeout_us) {
            return None;
        }
        self.line_quiet = true;
        self.idle()
    }

    /// The line went idle now, whatever the clock says.
    pub fn idle(&mut self) -> Option<Heard> {
        let first = self.decoder.idle();
        self.sift(first)
    }

    /// The next frame for this board the decoder holds (after a rescan).
    pub fn next_heard(&mut self) -> Option<Heard> {
        let next = self.decoder.poll();
        self.sift(next)
    }

    /// Counts `event` and the ones behind it until one is for this board. Bounded: a frame
    /// needs at least 8 bytes and the decoder buffers at most one frame's worth.
    fn sift(&mut self, mut event: Option<Result<Frame, DecodeError>>) -> Option<Heard> {
        for _ in 0..(MAX_FRAME / NOTHING_TO_SEND_LEN + 1) {
            match event.take()? {
                Ok(frame) => {
                    if let Some(heard) = self.keep(frame) {
                        return Some(heard);
                    }
                }
                Err(e) => self.count(e),
            }
            event = self.decoder.poll();
        }
        None
    }

    fn count(&mut self, e: DecodeError) {
        let s = &mut self.stats;
        let counter = match e {
            DecodeError::BadCrc { .. } => &mut s.bad_crc,
            DecodeError::TooLong { .. } => &mut s.too_long,
            DecodeError::Truncated { .. } => &mut s.truncated,
            DecodeError::UnsupportedVersion { .. } => &mut s.unsupported_version,
            DecodeError::InvalidAddress { .. } => &mut s.invalid_address,
            DecodeError::UnknownInstruction { .. } => &mut s.unknown_instruction,
            _ => &mut s.malformed,
        };
        *counter = counter.wrapping_add(1);
    }

    fn keep(&mut self, frame: Frame) -> Option<Heard> {
        let s = &mut self.stats;
        s.frames_ok = s.frames_ok.wrapping_add(1);
        if !frame.dst.reaches(self.address) || frame.src != Address::IA {
            s.frames_ignored = s.frames_ignored.wrapping_add(1);
            return None;
        }
        s.frames_for_me = s.frames_for_me.wrapping_add(1);
        let unicast = !frame.dst.is_broadcast();
        Some(Heard { frame, unicast })
    }
}
