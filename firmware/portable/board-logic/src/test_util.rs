//! Helpers shared by the host tests of the MF board and of the bus master.
use std::vec::Vec;

use bus_protocol::{Address, Frame, Message, MAX_FRAME};

/// MF board `n`'s address.
pub fn mf(n: u8) -> Address {
    Address::multi_function(n).unwrap()
}

/// The wire bytes of one frame.
pub fn bytes_of(src: Address, dst: Address, msg: impl Into<Message>) -> Vec<u8> {
    let mut buf = [0u8; MAX_FRAME];
    let n = Frame::new(src, dst, msg).encode(&mut buf).unwrap();
    buf[..n].to_vec()
}
