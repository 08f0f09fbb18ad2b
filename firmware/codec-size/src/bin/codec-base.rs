//! The skeleton of `codec-full` without the codecs: the flash it takes is not the codec's.
#![no_std]
#![no_main]

use bsp as _;

#[path = "../io.rs"]
mod io;

#[cortex_m_rt::entry]
fn main() -> ! {
    let mut buf = [0u8; 136];
    io::runtime();
    loop {
        let b = io::rx();
        if let Some(slot) = buf.get_mut(b as usize) {
            *slot = b;
        }
        io::tx(u32::from(b) + u32::from(buf[0]));
    }
}
