//! # The robot's RS485 bus protocol
//!
//! ## Concept
//!
//! All boards of the robot (the IA board, up to 15 multi-function boards, the power board)
//! share one half-duplex RS485 bus, 1 Mbaud 8N1 by default. RS485 has no master in hardware,
//! so the protocol adds one: **only the IA board talks on its own initiative**. It sends orders
//! (addressed to one board or broadcast to all) and it *polls* every board in turn with
//! [`Poll`]; a polled board then flushes up to `budget` queued frames (reports, acks) to the IA
//! and ends with [`NothingToSend`]. After each poll cycle the IA leaves the bus silent so every
//! board keeps CPU time. The timing rules live in [`timing`].
//!
//! Every exchange is a **frame**:
//!
//! ```text
//! A5 | 50+ver | dst | src | instruction | len | payload (len bytes) | CRC16 (hi, lo)
//! ```
//!
//! - the two sync bytes carry the protocol version (`A5 51` = version 1), so recorded traces
//!   keep decoding after the protocol evolves;
//! - addresses ([`Address`]): IA `0x00`, MF boards `0x01..=0x0F`, power `0x10`, broadcast `0xFF`;
//! - `len` is the payload length only (`0..=120`), so a frame is at most 128 bytes
//!   ([`MAX_FRAME`]): one RX buffer, 1.28 ms of bus time at 1 Mbaud;
//! - the CRC is CRC-16/IBM-3740 ([`CRC`]) over everything before it.
//!
//! A board that hears a broken frame (bad CRC, truncated, unknown instruction, malformed
//! payload) discards it silently and never answers; the IA counts the missing answer as a
//! timeout and moves on.
//!
//! The instruction set is one table ([`INSTRUCTIONS`], source in `instructions.rs`) that
//! generates the [`Instruction`] codes, the typed [`Message`] enum with one payload struct per
//! instruction, the payload codecs, and the metadata from which `specs/protocol.md` is
//! rendered. Servos are addressed with global IDs ([`GlobalServoId`]: board × 10 + local ID).
//!
//! ## Layers
//!
//! - [`FrameDecoder`] (raw layer): byte-at-a-time, checks sync, length and CRC, yields
//!   [`RawFrameRef`]s borrowed from its buffer (header + payload + stream [`Span`]) even for
//!   instructions it does not know. Resynchronises after garbage. This is what a trace
//!   recorder wants. Its resync logic is the shared core [`stream_core`], over
//!   [`BusFraming`]; the Dynamixel codec uses the same core.
//! - [`Decoder`] (typed layer): a `FrameDecoder` plus [`Frame::from_raw`], yields [`Frame`]s
//!   (addresses + [`Message`]). This is what a board's RX interrupt wants.
//! - [`encode`] / [`Frame::encode`] write a frame into a caller buffer; [`encode_raw`] writes
//!   arbitrary bytes (fault injection).
//!
//! Everything is `no_std`, allocation-free and panic-free on any input.
//!
//! ```
//! use bus_protocol::*;
//! let msg = MoveServos::new(1000, &[(12, 12546, 0), (17, 512, 200), (38, 125, 300)]).unwrap();
//! let frame = Frame::new(Address::IA, Address::BROADCAST, msg);
//! let mut buf = [0u8; MAX_FRAME];
//! let n = frame.encode(&mut buf).unwrap();
//! assert_eq!(buf[5], 18); // payload length of the seed's Move_3_Servos
//!
//! let mut dec = Decoder::new();
//! let got: Vec<_> = dec.events(&buf[..n]).collect();
//! assert_eq!(got, vec![Ok(frame.clone())]);
//! assert_eq!(
//!     frame.to_string(),
//!     "IA→ALL MoveServos 1000ms [12→12546 τ0, 17→512 τ200, 38→125 τ300]"
//! );
//! ```
//!
//! ## Features
//!
//! - `std`: `std::error::Error` impls and the specification renderer [`spec`].
//! - `defmt`: `defmt::Format` for errors, addresses, frames and messages.
#![no_std]
#![warn(missing_docs)]

#[cfg(any(test, feature = "std"))]
extern crate std;

pub mod address;
mod codec;
pub mod frame;
pub mod instructions;
pub mod timing;
pub mod wire;

#[cfg(any(test, feature = "std"))]
pub mod spec;

#[cfg(test)]
mod tests;

pub use address::{Address, AddressError, GlobalServoId, LocalServo, NodeKind, Nodes};
pub use codec::{encode, Decoder, Events, Frame};
pub use frame::{
    crc16, encode_raw, BusFraming, DecodeError, FrameDecoder, RawFrame, RawFrameRef, RawHeader,
    Span, Stats, CRC, MAX_FRAME, MAX_PAYLOAD, OVERHEAD, VERSION,
};
pub use instructions::*;
pub use timing::{BusTiming, LineConfig};
pub use wire::{EncodeError, PayloadError};
