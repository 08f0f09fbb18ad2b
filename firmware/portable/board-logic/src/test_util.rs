//! Helpers shared by the host tests of the MF board, the bus master and the IA board.
use std::vec::Vec;

use bus_protocol::{Address, Frame, Message, MAX_FRAME};

use crate::mf::{Ax12Port, ServoPwm};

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

/// PWM outputs wired to nothing.
pub struct NoPwm;
impl ServoPwm for NoPwm {
    fn set_pulse(&mut self, _: u8, _: u16) {}
}

/// An AX-12 bus with no servo on it.
pub struct NoAx12;
impl Ax12Port for NoAx12 {
    fn send(&mut self, _: &[u8]) {}
    fn recv(&mut self) -> Option<u8> {
        None
    }
}
