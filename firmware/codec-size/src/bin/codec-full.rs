//! Both wire codecs as the boards use them: the bus protocol's typed decoder (push, poll,
//! idle) and encoder for every message, the Dynamixel status decoder and instruction encoder
//! (the MF board's side; a servo's side, the instruction decoder, runs in the rig's emulator
//! only).
#![no_std]
#![no_main]

use bsp as _;
use bus_protocol::{Decoder, Frame, MAX_FRAME};
use dynamixel::{InstructionPacket, StatusDecoder, StatusPacket, MAX_PACKET};

#[path = "../io.rs"]
mod io;

fn bus_event(e: Result<Frame, bus_protocol::DecodeError>, out: &mut [u8; MAX_FRAME]) {
    match e {
        // Re-encode (the encoder of every message), answer with the length.
        Ok(f) => io::tx(f.encode(out).map_or(0, |n| n as u32)),
        Err(_) => io::tx(u32::MAX),
    }
}

fn status_event(e: Result<StatusPacket, dynamixel::DecodeError>, out: &mut [u8; MAX_PACKET]) {
    match e {
        Ok(s) => {
            let p = InstructionPacket::read(s.id, io::rx(), 2);
            io::tx(p.encode(out).map_or(0, |n| n as u32));
        }
        Err(_) => io::tx(u32::MAX - 1),
    }
}

#[cortex_m_rt::entry]
fn main() -> ! {
    let mut bus = Decoder::new();
    let mut status = StatusDecoder::new();
    let mut frame = [0u8; MAX_FRAME];
    let mut packet = [0u8; MAX_PACKET];
    loop {
        let b = io::rx();
        let idle = io::rx() == 0;
        let mut ev = if idle { bus.idle() } else { bus.push(b) };
        while let Some(e) = ev {
            bus_event(e, &mut frame);
            ev = bus.poll();
        }
        let mut ev = if idle { status.idle() } else { status.push(b) };
        while let Some(e) = ev {
            status_event(e, &mut packet);
            ev = status.poll();
        }
    }
}
