//! defmt frames as an LPC image's defmt-rtt writes them (rzCOBS, 0-terminated; the bsp's
//! u64 µs timestamp), for a fake probe's RTT buffer.
#![allow(dead_code)]
use std::path::Path;

use object::{Object, ObjectSymbol};

/// One argument of a frame.
pub enum Arg<'a> {
    /// `{=u8}`.
    U8(u8),
    /// `{=u32}`.
    U32(u32),
    /// `{=str}`: u32 length, then the bytes.
    Str(&'a str),
}

/// The frame of the format string `format` of the image at `elf`, logged at `timestamp_us`.
pub fn frame(elf: &Path, format: &str, timestamp_us: u64, args: &[Arg<'_>]) -> Vec<u8> {
    let bytes = std::fs::read(elf).unwrap();
    let file = object::File::parse(&*bytes).unwrap();
    let needle = format!("\"data\":\"{format}\"");
    let index = file
        .symbols()
        .find(|s| s.name().is_ok_and(|n| n.contains(&needle)))
        .unwrap_or_else(|| panic!("no defmt string {format} in {}", elf.display()))
        .address() as u16;
    let mut raw = index.to_le_bytes().to_vec();
    raw.extend(timestamp_us.to_le_bytes());
    for arg in args {
        match arg {
            Arg::U8(v) => raw.push(*v),
            Arg::U32(v) => raw.extend(v.to_le_bytes()),
            Arg::Str(s) => {
                raw.extend((s.len() as u32).to_le_bytes());
                raw.extend(s.as_bytes());
            }
        }
    }
    let mut out = rzcobs::encode(&raw);
    out.push(0);
    out
}

/// The MF's boot line, then an `alive` line a second later.
pub fn mf_boot_then_alive(elf: &Path) -> Vec<u8> {
    let mut stream = frame(
        elf,
        "boot board={=str} address={=u8} version={=str} chip={=str}",
        120,
        &[
            Arg::Str("MF"),
            Arg::U8(1),
            Arg::Str("0.1.0"),
            Arg::Str("LPC1769"),
        ],
    );
    stream.extend(frame(
        elf,
        "alive uptime_ms={=u32}",
        1_000_000,
        &[Arg::U32(1000)],
    ));
    stream
}
