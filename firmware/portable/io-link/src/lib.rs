//! The I/O link: how a QEMU-emulated board reaches the pins QEMU does not model.
//!
//! # The concept
//!
//! A real LPC1769 board reads its 4 address switches on GPIO pins, drives hobby servos with PWM,
//! counts encoder edges with timers and samples analog inputs. QEMU's `lm3s6965evb` models none
//! of what those pins are wired to. So under QEMU the board-support layer carries that traffic
//! over one dedicated UART (UART2, "the I/O link") to the rig, which plays the board's pins:
//! it answers with the straps (address switches, jumpers) at boot and, in later capabilities,
//! receives PWM outputs and feeds encoder counts, ADC and GPIO levels.
//!
//! The board logic never sees this link: it talks to small traits (servo outputs, straps, ...)
//! which the `qemu` board-support layer implements with this crate and the `lpc1769` layer with
//! real peripherals. See `specs/io-link.md` for the wire-level specification.
//!
//! # Framing
//!
//! Each message is a [`postcard`] encoding of [`ToBoard`] or [`FromBoard`], COBS-framed and
//! terminated by a `0x00` byte. COBS guarantees `0x00` never appears inside a frame, so a
//! receiver that starts mid-stream resynchronises at the next delimiter. The link is a
//! byte-exact virtual wire (a Unix socket), so no CRC is needed.
#![no_std]
#![deny(missing_docs)]

use serde::{Deserialize, Serialize};

/// Largest encoded frame, delimiter included. Bounds the buffers on both sides.
pub const MAX_FRAME: usize = 64;

/// Which board a firmware image is; reported in [`FromBoard::Hello`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum BoardKind {
    /// The IA (strategy) board: bus master.
    Ia,
    /// A multi-function board: servos, AX-12, DC motors.
    MultiFunction,
    /// The power board: battery and emergency stop.
    Power,
}

impl BoardKind {
    /// Short name used in logs and traces.
    pub const fn name(self) -> &'static str {
        match self {
            BoardKind::Ia => "IA",
            BoardKind::MultiFunction => "MF",
            BoardKind::Power => "POWER",
        }
    }
}

/// What a board's strap pins read at reset.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct Straps {
    /// The 4 address switches of a multi-function board (bit 0 = switch 1). Only the low
    /// nibble is meaningful; boards reject anything else.
    pub address_switches: u8,
    /// Jumpers and configuration inputs (IA: bit 0 = big robot, bit 1 = team colour).
    pub jumpers: u8,
}

/// Messages from the rig to the board.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum ToBoard {
    /// The strap pins, sent once after the board says [`FromBoard::Hello`] (or unprompted as
    /// soon as the link connects; the board waits for it at boot).
    Straps(Straps),
    /// The two encoder counters of an MF board (quadrature counts since reset, wrapping,
    /// positive forward), as its QEI and capture inputs would read them. Pushed by the rig
    /// every [`ENCODER_PERIOD_US`], [`ENCODER_LEAD_US`] before each millisecond of guest time,
    /// to the boards whose scenario has a chassis; the board keeps the latest.
    Encoders {
        /// Left encoder wheel.
        left: i32,
        /// Right encoder wheel.
        right: i32,
    },
    /// Sent before the straps by a rig whose clock follows a `wfi`: the board may idle with
    /// `wfi`, as a real chip does. A rig on the host clock (a QEMU board standing in for
    /// hardware on the bench) sends it, since QEMU then sleeps through idle time in real time;
    /// so does the lockstep rig when its plugin keeps the one clock across a sleep (QEMU
    /// jumps its clock to the next deadline, the plugin accounts and bounds the jump). Without
    /// it (a lockstep plugin that cannot) the board idles by polling.
    IdleWithWfi,
    /// The power board's battery ADC pin (the battery through the board's divider), as its
    /// 12-bit ADC reads it: pushed by the rig every [`BATTERY_PERIOD_US`] to a power board,
    /// after the `Straps`; the board converts it (`board_logic::power::BatteryConfig`).
    BatteryAdc {
        /// ADC counts, `0..=4095`.
        counts: u16,
    },
    /// The power board's emergency-stop input: sent once after the `Straps` and at each
    /// change of the button.
    Estop {
        /// The button is pressed (the loop is open).
        pressed: bool,
    },
    /// The IA board's panel (start jack, colour switch, strategy potentiometer, small/big
    /// jumper, buttons): sent once after the `Straps` and at each change.
    Panel(Panel),
    /// The opponents' positions as the beacon system gives them to the IA board, every
    /// [`BEACON_PERIOD_US`] once the `Straps` are sent; `count` of `positions` are meaningful.
    Beacon {
        /// How many opponents are seen (`0..=MAX_BEACONS`).
        count: u8,
        /// Their centres (x, y), mm, in the table frame.
        positions: [(i16, i16); MAX_BEACONS],
    },
}

/// Opponents a [`ToBoard::Beacon`] carries.
pub const MAX_BEACONS: usize = 4;

/// Period of the rig's [`ToBoard::Beacon`] pushes (µs of guest time): the beacon system's
/// update rate, twice the IA's re-planning rate.
pub const BEACON_PERIOD_US: u64 = 50_000;

/// What the IA board's panel inputs read.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct Panel {
    /// The start jack is in its socket.
    pub jack_inserted: bool,
    /// The colour switch on the second colour (green).
    pub colour_green: bool,
    /// The strategy potentiometer, 12-bit ADC counts (`0..=4095`).
    pub strategy_pot: u16,
    /// The small/big jumper on "big robot".
    pub big_robot: bool,
    /// Buttons held: bit 0 the push button, bit 1 free button 1, bit 2 free button 2.
    pub buttons: u8,
}

/// Period of the rig's [`ToBoard::BatteryAdc`] pushes (µs of guest time).
pub const BATTERY_PERIOD_US: u64 = 10_000;

/// Period of the rig's [`ToBoard::Encoders`] pushes (µs of guest time).
pub const ENCODER_PERIOD_US: u64 = 1_000;
/// How long before each whole millisecond the rig samples and pushes the counts (µs): a
/// frame of at most 13 bytes takes 130 µs at the link's 1 Mbaud, so the counts are on the
/// board before a control step on its 1 kHz tick reads them, 250 µs old.
pub const ENCODER_LEAD_US: u64 = 250;

/// Messages from the board to the rig.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum FromBoard {
    /// First message after reset: the board is up and waits for its straps.
    Hello {
        /// Which board this image is.
        kind: BoardKind,
    },
    /// The six hobby-servo PWM outputs changed (MF boards). Pulse widths in units of 0.1 µs,
    /// 0 = output off; sent whenever one changes, at most once per board tick (1 ms).
    Pwm {
        /// Pulse width of channels 0..=5.
        pulses: [u16; PWM_CHANNELS],
    },
    /// The two DC motor duties of an MF board, in 1/10000 of the battery voltage
    /// (`-10000..=10000`, positive forward), as its MCPWM would drive the H-bridges; sent after
    /// a control step whenever one changed.
    Motors {
        /// Left motor duty.
        left: i16,
        /// Right motor duty.
        right: i16,
    },
    /// The power board's outputs changed (and once after its boot line): the 30 A MOSFET that
    /// feeds the motors, and the low-battery alarm.
    Power {
        /// The MOSFET conducts: the motors have their supply.
        mosfet_on: bool,
        /// The low-battery alarm (buzzer, LED) is on.
        low_battery: bool,
    },
    /// The IA board's LEDs changed (and once after its boot line): bit n lit.
    Leds {
        /// The LEDs, bit n = LED n.
        bits: u8,
    },
}

/// Full scale of [`FromBoard::Motors`] duties: 10000 = 100 % of the battery voltage.
pub const DUTY_FULL_SCALE: i16 = 10_000;

/// Number of hobby-servo PWM outputs of an MF board (the LPC1769's PWM1 has six).
pub const PWM_CHANNELS: usize = 6;

/// Why a frame could not be encoded or decoded.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[non_exhaustive]
pub enum LinkError {
    /// The frame exceeded [`MAX_FRAME`] bytes before its delimiter; it was dropped.
    Overlong,
    /// The frame was complete but did not decode as a message of the expected type.
    Malformed,
    /// The output buffer is too small for the encoded frame.
    BufferTooSmall,
}

impl core::fmt::Display for LinkError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(match self {
            LinkError::Overlong => "I/O-link frame longer than MAX_FRAME bytes",
            LinkError::Malformed => "I/O-link frame does not decode as a message",
            LinkError::BufferTooSmall => "buffer too small for the I/O-link frame",
        })
    }
}

/// Encodes `msg` as one COBS frame (delimiter included) into `buf`; returns the frame.
pub fn encode<'b, T: Serialize>(msg: &T, buf: &'b mut [u8]) -> Result<&'b [u8], LinkError> {
    postcard::to_slice_cobs(msg, buf)
        .map(|frame| &*frame)
        .map_err(|_| LinkError::BufferTooSmall)
}

/// A streaming decoder: feed it one byte at a time, as an RX interrupt receives them.
pub struct Decoder<T> {
    acc: postcard::accumulator::CobsAccumulator<MAX_FRAME>,
    _msg: core::marker::PhantomData<T>,
}

impl<T> Default for Decoder<T> {
    fn default() -> Self {
        Self::new()
    }
}

impl<T> Decoder<T> {
    /// A decoder waiting for the start of a frame.
    pub const fn new() -> Self {
        Self {
            acc: postcard::accumulator::CobsAccumulator::new(),
            _msg: core::marker::PhantomData,
        }
    }
}

impl<T: for<'de> Deserialize<'de>> Decoder<T> {
    /// Feeds one byte; returns a message or an error when a frame ends, `None` otherwise.
    pub fn push(&mut self, byte: u8) -> Option<Result<T, LinkError>> {
        use postcard::accumulator::FeedResult;
        match self.acc.feed::<T>(&[byte]) {
            FeedResult::Consumed => None,
            FeedResult::OverFull(_) => Some(Err(LinkError::Overlong)),
            FeedResult::DeserError(_) => Some(Err(LinkError::Malformed)),
            FeedResult::Success { data, .. } => Some(Ok(data)),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn round_trip<T>(msg: &T) -> T
    where
        T: Serialize + for<'de> Deserialize<'de>,
    {
        let mut buf = [0u8; MAX_FRAME];
        let frame = encode(msg, &mut buf).expect("fits");
        assert_eq!(frame.last(), Some(&0), "frames end with the COBS delimiter");
        assert!(
            !frame[..frame.len() - 1].contains(&0),
            "no delimiter inside"
        );
        let mut dec = Decoder::<T>::new();
        let (last, body) = frame.split_last().unwrap();
        for &b in body {
            assert!(dec.push(b).is_none(), "no message before the delimiter");
        }
        dec.push(*last)
            .expect("a message at the delimiter")
            .expect("decodes")
    }

    proptest! {
        #[test]
        fn straps_round_trip(address_switches: u8, jumpers: u8) {
            let msg = ToBoard::Straps(Straps { address_switches, jumpers });
            prop_assert_eq!(round_trip(&msg), msg);
        }

        #[test]
        fn garbage_never_panics_and_resyncs(garbage in proptest::collection::vec(any::<u8>(), 0..200)) {
            let mut dec = Decoder::<ToBoard>::new();
            for b in garbage {
                let _ = dec.push(b);
            }
            // A delimiter ends whatever the garbage was; the next frame decodes.
            let _ = dec.push(0);
            let msg = ToBoard::Straps(Straps { address_switches: 3, jumpers: 1 });
            let mut buf = [0u8; MAX_FRAME];
            let mut got = None;
            for &b in encode(&msg, &mut buf).unwrap() {
                if let Some(r) = dec.push(b) { got = Some(r); }
            }
            prop_assert_eq!(got, Some(Ok(msg)));
        }
    }

    proptest! {
        #[test]
        fn pwm_round_trip(pulses: [u16; PWM_CHANNELS]) {
            let msg = FromBoard::Pwm { pulses };
            prop_assert_eq!(round_trip(&msg), msg);
        }
    }

    proptest! {
        #[test]
        fn encoders_and_motors_round_trip(left: i32, right: i32, ml: i16, mr: i16) {
            let msg = ToBoard::Encoders { left, right };
            prop_assert_eq!(round_trip(&msg), msg);
            let msg = FromBoard::Motors { left: ml, right: mr };
            prop_assert_eq!(round_trip(&msg), msg);
        }
    }

    #[test]
    fn the_largest_encoders_frame_fits_the_lead() {
        let mut buf = [0u8; MAX_FRAME];
        let msg = ToBoard::Encoders {
            left: i32::MIN,
            right: i32::MIN,
        };
        let n = encode(&msg, &mut buf).unwrap().len();
        // 10 bits a character at 1 Mbaud.
        assert!(n as u64 * 10 < ENCODER_LEAD_US, "{n} bytes");
    }

    proptest! {
        #[test]
        fn power_messages_round_trip(counts: u16, pressed: bool, mosfet_on: bool, low: bool) {
            let msg = ToBoard::BatteryAdc { counts };
            prop_assert_eq!(round_trip(&msg), msg);
            let msg = ToBoard::Estop { pressed };
            prop_assert_eq!(round_trip(&msg), msg);
            let msg = FromBoard::Power { mosfet_on, low_battery: low };
            prop_assert_eq!(round_trip(&msg), msg);
        }
    }

    #[test]
    fn idle_with_wfi_round_trip() {
        assert_eq!(round_trip(&ToBoard::IdleWithWfi), ToBoard::IdleWithWfi);
    }

    #[test]
    fn hello_round_trip() {
        for kind in [BoardKind::Ia, BoardKind::MultiFunction, BoardKind::Power] {
            let msg = FromBoard::Hello { kind };
            assert_eq!(round_trip(&msg), msg);
        }
    }

    #[test]
    fn overlong_frame_is_reported() {
        let mut dec = Decoder::<ToBoard>::new();
        let errors: usize = (0..MAX_FRAME + 10)
            .filter_map(|_| dec.push(0x55))
            .filter(|r| *r == Err(LinkError::Overlong))
            .count();
        assert!(errors >= 1);
    }

    #[test]
    fn malformed_frame_is_reported() {
        let mut dec = Decoder::<ToBoard>::new();
        // COBS of [0x07] (variant 7 does not exist) then the delimiter.
        assert_eq!(dec.push(0x02), None);
        assert_eq!(dec.push(0x07), None);
        assert_eq!(dec.push(0x00), Some(Err(LinkError::Malformed)));
    }

    #[test]
    fn small_buffer_is_an_error() {
        let mut buf = [0u8; 2];
        let msg = ToBoard::Straps(Straps {
            address_switches: 15,
            jumpers: 255,
        });
        assert_eq!(encode(&msg, &mut buf), Err(LinkError::BufferTooSmall));
    }
}
