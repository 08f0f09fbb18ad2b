//! Arbitrary bytes through the status decoder; decoded packets must re-encode to input bytes.
#![no_main]

use dynamixel::{StatusDecoder, MAX_PACKET};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let mut packets = Vec::new();
    StatusDecoder::new().feed_all(data, |e| {
        if let Ok(p) = e {
            packets.push(p);
        }
    });
    for p in packets {
        let mut buf = [0u8; MAX_PACKET];
        let n = p.encode(&mut buf).expect("a decoded packet re-encodes");
        assert!(data.windows(n).any(|w| w == &buf[..n]));
    }
});
