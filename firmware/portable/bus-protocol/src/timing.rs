//! Line settings and bus timing rules.
//!
//! The bus runs at 1 Mbaud 8N1 by default: one character is 10 bits, 10 µs on the wire. Rules
//! that concern the wire (gaps inside a frame, silence between frames) are expressed in
//! *character times* so they scale with the baud rate; rules that concern a node's reaction time
//! (answer window, poll cycle) are fixed durations in µs.

/// Parity setting of the UART.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum Parity {
    /// No parity bit.
    None,
    /// Even parity.
    Even,
    /// Odd parity.
    Odd,
}

/// UART line configuration of the bus (default 1 Mbaud, 8 data bits, no parity, 1 stop bit).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct LineConfig {
    /// Baud rate in bit/s.
    pub baud: u32,
    /// Data bits per character (normally 8).
    pub data_bits: u8,
    /// Parity.
    pub parity: Parity,
    /// Stop bits (1 or 2).
    pub stop_bits: u8,
}

/// Alias used by the rig: the same type seen as the bus timing source.
pub type BusTiming = LineConfig;

impl Default for LineConfig {
    fn default() -> Self {
        Self::DEFAULT
    }
}

impl LineConfig {
    /// 1 Mbaud 8N1.
    pub const DEFAULT: LineConfig = LineConfig {
        baud: 1_000_000,
        data_bits: 8,
        parity: Parity::None,
        stop_bits: 1,
    };

    /// 8N1 at the given baud rate (a zero baud rate is treated as 1 bit/s so nothing divides by
    /// zero).
    pub const fn with_baud(baud: u32) -> LineConfig {
        LineConfig {
            baud: if baud == 0 { 1 } else { baud },
            ..Self::DEFAULT
        }
    }

    /// Bits on the wire per character: start + data + parity + stop.
    pub const fn bits_per_char(&self) -> u32 {
        let parity = match self.parity {
            Parity::None => 0,
            _ => 1,
        };
        1 + self.data_bits as u32 + parity + self.stop_bits as u32
    }

    const fn baud_nonzero(&self) -> u64 {
        if self.baud == 0 {
            1
        } else {
            self.baud as u64
        }
    }

    /// Wire time of one character in ns (rounded up).
    pub const fn char_time_ns(&self) -> u64 {
        (self.bits_per_char() as u64 * 1_000_000_000).div_ceil(self.baud_nonzero())
    }

    /// Wire time of one character in µs (rounded up).
    pub const fn char_time_us(&self) -> u64 {
        (self.bits_per_char() as u64 * 1_000_000).div_ceil(self.baud_nonzero())
    }

    /// Wire time of `n` characters in ns (rounded up).
    pub const fn chars_time_ns(&self, n: u32) -> u64 {
        (n as u64 * self.bits_per_char() as u64 * 1_000_000_000).div_ceil(self.baud_nonzero())
    }

    /// Wire time of a frame with `payload_len` payload bytes, in ns.
    pub const fn frame_time_ns(&self, payload_len: usize) -> u64 {
        self.chars_time_ns((crate::frame::OVERHEAD + payload_len) as u32)
    }

    /// Line silence after which a receiver treats the line as idle (calls
    /// [`FrameDecoder::idle`](crate::FrameDecoder::idle)), in ns.
    pub const fn idle_timeout_ns(&self) -> u64 {
        self.chars_time_ns(IDLE_TIMEOUT_CHARS)
    }

    /// Minimum silence between the end of a frame and the start of the next one, in ns.
    pub const fn inter_frame_silence_ns(&self) -> u64 {
        self.chars_time_ns(INTER_FRAME_SILENCE_CHARS)
    }
}

/// A sender must not leave more than this many character times of silence between two bytes of
/// one frame (20 µs at 1 Mbaud; in practice frames are sent back to back from a FIFO or DMA).
pub const MAX_INTRA_FRAME_GAP_CHARS: u32 = 2;

/// A receiver that hears no byte for this many character times while a frame is incomplete
/// declares it truncated (40 µs at 1 Mbaud).
pub const IDLE_TIMEOUT_CHARS: u32 = 4;

/// Minimum silence between the end of a frame and the first byte of the next one, whoever
/// sends it (50 µs at 1 Mbaud). Longer than [`IDLE_TIMEOUT_CHARS`] so that every receiver has
/// reset its decoder, and long enough for the RS485 driver-enable turnaround.
pub const INTER_FRAME_SILENCE_CHARS: u32 = 5;

/// A polled or addressed board must start its answer within this time after the end of the
/// IA's frame, otherwise the IA counts a timeout (seed: a question/answer takes 200-500 µs).
pub const ANSWER_WINDOW_US: u32 = 1_000;

/// The IA polls every present board once per poll cycle, then leaves the bus silent until the
/// end of the cycle so that every board keeps CPU time.
pub const POLL_CYCLE_US: u32 = 10_000;

/// Maximum number of frames a board may send in answer to one `Poll` (also the default budget
/// carried by `Poll`).
pub const MAX_POLL_BUDGET: u8 = 8;

/// After this many consecutive timeouts the IA reports a board absent (it keeps polling it once
/// per cycle).
pub const ABSENT_AFTER_TIMEOUTS: u8 = 3;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_char_time() {
        let l = LineConfig::default();
        assert_eq!(l.bits_per_char(), 10);
        assert_eq!(l.char_time_ns(), 10_000);
        assert_eq!(l.char_time_us(), 10);
        assert_eq!(l.frame_time_ns(18), 260_000);
        assert_eq!(l.idle_timeout_ns(), 40_000);
        assert_eq!(l.inter_frame_silence_ns(), 50_000);
        let slow = LineConfig::with_baud(115_200);
        assert_eq!(slow.char_time_ns(), 86_806);
        assert_eq!(LineConfig::with_baud(0).baud, 1);
    }
}
