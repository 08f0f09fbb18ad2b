//! Both wire codecs as the boards use them: the bus protocol's typed decoder (push, poll,
//! idle) and encoder for every message (the IA encodes the orders, the boards their reports),
//! the instruction table's routing (who may send an instruction, to whom: the MF board's
//! answer to orders it does not implement), the Dynamixel status decoder (with its
//! parameters) and the encoder of the instructions the MF board sends (READ of the present
//! position, WRITE of goal, speed and torque). A servo's side, the instruction decoder, runs in
//! the rig's emulator only.
#![no_std]
#![no_main]

use bsp as _;
use bus_protocol::{Decoder, Frame, NodeKind, MAX_FRAME};
use dynamixel::{InstructionPacket, StatusDecoder, StatusPacket, MAX_PACKET};

#[path = "../io.rs"]
mod io;

fn bus_event(e: Result<Frame, bus_protocol::DecodeError>, out: &mut [u8; MAX_FRAME]) {
    match e {
        // Re-encode (the encoder of every message), answer with the length and the routing.
        Ok(f) => {
            // The MF board refuses the orders for MF boards it does not implement.
            let i = f.message.instruction();
            let refuse = i.senders().contains(NodeKind::Ia)
                && i.addressees().contains(NodeKind::MultiFunction);
            io::tx(f.encode(out).map_or(0, |n| n as u32) | u32::from(refuse) << 16);
        }
        Err(_) => io::tx(u32::MAX),
    }
}

fn status_event(e: Result<StatusPacket, dynamixel::DecodeError>, out: &mut [u8; MAX_PACKET]) {
    match e {
        Ok(s) => {
            io::tx(u32::from(s.error.bits()) | u32::from(s.param_u16(0).unwrap_or(0)) << 8);
            // The next transaction: a READ, or a WRITE of 4 or 6 data bytes.
            let data = [io::rx(), io::rx(), io::rx(), io::rx(), io::rx(), io::rx()];
            let p = match io::rx() {
                0 => Ok(InstructionPacket::read(s.id, io::rx(), 2)),
                n => InstructionPacket::write(s.id, io::rx(), &data[..4 + 2 * (n & 1) as usize]),
            };
            io::tx(p.and_then(|p| p.encode(out)).map_or(0, |n| n as u32));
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
    io::runtime();
    loop {
        let b = io::rx();
        let idle = io::rx() == 0;
        let mut ev = if idle { bus.idle() } else { bus.push(b) };
        while let Some(e) = ev {
            bus_event(e, &mut frame);
            ev = bus.poll();
        }
        if io::rx() == 0 {
            // A new AX-12 transaction starts.
            status.reset();
        }
        let mut ev = if idle { status.idle() } else { status.push(b) };
        while let Some(e) = ev {
            status_event(e, &mut packet);
            ev = status.poll();
        }
    }
}
