//! # Dynamixel protocol 1.0 (AX-12)
//!
//! ## Concept
//!
//! AX-12 smart servos share a half-duplex TTL UART bus (1 Mbps by default) with their master
//! (here, a multi-function board). The master sends **instruction packets**; the addressed
//! servo answers with a **status packet** (depending on its status return level); a packet to
//! the broadcast ID `0xFE` is executed by every servo and never answered.
//!
//! ```text
//! instruction:  FF FF  ID  LEN  INST  PARAM…  CHK      LEN = number of params + 2
//! status:       FF FF  ID  LEN  ERR   PARAM…  CHK      CHK = !(ID + LEN + INST/ERR + Σ PARAM)
//! ```
//!
//! Instructions: PING `0x01`, READ `0x02` (address, length), WRITE `0x03` (address, data…),
//! REG_WRITE `0x04`, ACTION `0x05`, RESET `0x06`, SYNC_WRITE `0x83` (to `0xFE`: address, L,
//! then N × [ID, L data bytes]; LEN = (L + 1)·N + 4). The status error byte is an
//! [`ErrorFlags`] set. The servo's state is its **control table** ([`AX12_CONTROL_TABLE`]),
//! which READ and WRITE address byte by byte.
//!
//! ## API
//!
//! - Master side (the MF board): build an [`InstructionPacket`], [`encode`](InstructionPacket::encode)
//!   it, ask [`expects_status`](InstructionPacket::expects_status) whether to wait for an answer,
//!   and feed the received bytes to a [`StatusDecoder`].
//! - Servo side (the AX-12 emulator): feed the bus to an [`InstructionDecoder`], answer with a
//!   [`StatusPacket`].
//! - Both decoders are byte-at-a-time, resynchronise after garbage, report typed
//!   [`DecodeError`]s, and never panic. After any event, call `poll()` until it returns `None`
//!   (a rescan can reveal a second packet); call `idle()` when the line goes silent.
//! - [`units`]: position ↔ degrees, speed ↔ rpm, and [`moving_speed_for`] (the seed's
//!   `AX12_Calculate_speed`).
//!
//! ```
//! use dynamixel::*;
//! let mut buf = [0u8; MAX_PACKET];
//! let n = InstructionPacket::write(7, addr::GOAL_POSITION, &512u16.to_le_bytes())
//!     .unwrap()
//!     .encode(&mut buf)
//!     .unwrap();
//! assert_eq!(&buf[..n], &[0xFF, 0xFF, 0x07, 0x05, 0x03, 0x1E, 0x00, 0x02, 0xD0]);
//!
//! let mut dec = InstructionDecoder::new();
//! let got = buf[..n].iter().find_map(|&b| dec.push(b)).unwrap().unwrap();
//! assert!(got.expects_status(2));
//! assert_eq!(got.to_string(), "→7 WRITE @30 [00 02]");
//! ```
//!
//! ## Features
//!
//! - `std`: `std::error::Error` impls.
//! - `defmt`: `defmt::Format` for errors and flags.
#![no_std]
#![warn(missing_docs)]

#[cfg(any(test, feature = "std"))]
extern crate std;

mod packet;
pub mod table;
pub mod units;

#[cfg(test)]
mod tests;

pub use packet::*;
pub use table::{
    addr, default_image, register_at, register_containing, register_named, Access, Area, Register,
    AX12_CONTROL_TABLE, CONTROL_TABLE_SIZE,
};
pub use units::{
    degrees_to_position, moving_speed_for, position_to_degrees, rpm_to_speed, speed_to_rpm,
};
