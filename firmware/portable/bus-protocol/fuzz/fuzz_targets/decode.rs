//! Feeds arbitrary bytes to the streaming decoder (with idle signals at 0x00 0x00 pairs) and
//! checks that every decoded frame re-encodes to bytes present in the input.
#![no_main]

use bus_protocol::{Decoder, MAX_FRAME};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let mut d = Decoder::new();
    let mut frames = Vec::new();
    for &b in data {
        let mut ev = d.push(b);
        while let Some(e) = ev {
            if let Ok(f) = e {
                frames.push(f);
            }
            ev = d.poll();
        }
    }
    let mut ev = d.idle();
    while let Some(e) = ev {
        if let Ok(f) = e {
            frames.push(f);
        }
        ev = d.poll();
    }
    for f in frames {
        let mut buf = [0u8; MAX_FRAME];
        let n = f.encode(&mut buf).expect("a decoded frame re-encodes");
        assert!(data.windows(n).any(|w| w == &buf[..n]), "re-encoded frame not in input");
    }
});
