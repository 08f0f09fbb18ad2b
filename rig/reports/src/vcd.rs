//! `bus.vcd`: every wire of the run at bit level, for PulseView, GTKWave and sigrok.
//!
//! One 1-bit signal per wire (`bus`, `ax12:<board>`, `link:<board>`, named `bus`, `ax12_<board>`,
//! `link_<board>` in the file: see [`signal_name`]), idle high; each recorded character as 8N1
//! at its wire's baud rate from its wire start: start bit low, 8 data bits LSB first, stop bit
//! high. Timescale 1 ns, times are run time (the trace's virtual clock), shifted only if the
//! trace starts before 1 µs (then a `$comment` gives the offset).
//!
//! Colliding characters (whose wire times overlap) are drawn as the hub's corruption model
//! has it: the dominant level wins, so the line is low wherever any driver's bit is low.
//! Characters that collided while starting together therefore decode to their `line` value.
//!
//! To decode a wire with sigrok: `sigrok-cli -I vcd -i bus.vcd -P uart:rx=bus:baudrate=1000000
//! -A uart=rx-data` (a long run at 1 ns is many samples: add `-I vcd:downsample=10` for 1 Mbaud).
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use crate::run_dir::{baud_of, read_report, read_trace, Line, WireByte, BUS_WIRE};
use crate::Error;

/// One signal of the VCD.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Signal {
    /// The wire as the trace names it (`ax12:mf1`).
    pub wire: String,
    /// Its name in the VCD (`ax12_mf1`), usable in a sigrok decoder option.
    pub name: String,
    /// Its VCD identifier code.
    pub code: String,
    /// Its baud rate.
    pub baud: u32,
}

/// The VCD name of `wire`: characters other than ASCII letters, digits and `_` become `_`
/// (`ax12:mf1` → `ax12_mf1`), since sigrok splits its options at `:`.
pub fn signal_name(wire: &str) -> String {
    let s: String = wire
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '_' {
                c
            } else {
                '_'
            }
        })
        .collect();
    if s.is_empty() {
        "_".to_string()
    } else {
        s
    }
}

/// VCD identifier code of signal `k`: printable ASCII `!`..`~`, base 94.
fn code(mut k: usize) -> String {
    let mut s = String::new();
    loop {
        s.push(char::from(b'!' + (k % 94) as u8));
        k /= 94;
        if k == 0 {
            return s;
        }
        k -= 1;
    }
}

/// The signals of a run: `bus` first, then the wires of `lines`, then any other wire of the
/// trace in order of first appearance. A wire named in `lines` but silent is a flat signal.
pub fn signals(trace: &[WireByte], lines: &[Line]) -> Vec<Signal> {
    let mut wires: Vec<String> = vec![BUS_WIRE.to_string()];
    for w in lines
        .iter()
        .map(|l| &l.name)
        .chain(trace.iter().map(|b| &b.wire))
    {
        if !wires.contains(w) {
            wires.push(w.clone());
        }
    }
    // Distinct VCD names even if two wires sanitise alike.
    let mut names: Vec<String> = Vec::new();
    wires
        .into_iter()
        .enumerate()
        .map(|(k, wire)| {
            let mut name = signal_name(&wire);
            while names.contains(&name) {
                name.push('_');
            }
            names.push(name.clone());
            Signal {
                baud: baud_of(lines, &wire),
                name,
                code: code(k),
                wire,
            }
        })
        .collect()
}

/// The low intervals `[from, to)` (ns) of one 8N1 character starting at `start_ns`.
fn low_intervals(byte: u8, start_ns: f64, bit_ns: f64, out: &mut Vec<(u64, u64)>) {
    let at = |k: u32| (start_ns + f64::from(k) * bit_ns).round().max(0.0) as u64;
    // Bit k of the frame: 0 start, 1..=8 data LSB first, 9 stop.
    let level = |k: u32| match k {
        0 => false,
        1..=8 => byte >> (k - 1) & 1 == 1,
        _ => true,
    };
    let mut k = 0;
    while k < 10 {
        if level(k) {
            k += 1;
            continue;
        }
        let from = k;
        while k < 10 && !level(k) {
            k += 1;
        }
        out.push((at(from), at(k)));
    }
}

/// The VCD text of `trace` with the baud rates of `lines`.
pub fn render(trace: &[WireByte], lines: &[Line]) -> String {
    let signals = signals(trace, lines);
    let min_start_ns = trace
        .iter()
        .map(|b| b.start_ns as f64)
        .fold(f64::INFINITY, f64::min);
    let offset_ns = if min_start_ns < 1_000.0 {
        1_000.0 - min_start_ns
    } else {
        0.0
    };
    // Per signal: merged low intervals, then the level changes of all signals in time order.
    let mut changes: Vec<(u64, usize, bool)> = Vec::new();
    let mut last_ns = 0u64;
    for (k, sig) in signals.iter().enumerate() {
        let bit_ns = 1e9 / f64::from(sig.baud.max(1));
        let mut lows = Vec::new();
        for b in trace.iter().filter(|b| b.wire == sig.wire) {
            low_intervals(b.byte, b.start_ns as f64 + offset_ns, bit_ns, &mut lows);
            last_ns = last_ns.max((b.start_ns as f64 + offset_ns + 12.0 * bit_ns).round() as u64);
        }
        lows.sort_unstable();
        let mut merged: Vec<(u64, u64)> = Vec::new();
        for (from, to) in lows {
            match merged.last_mut() {
                Some(last) if from <= last.1 => last.1 = last.1.max(to),
                _ => merged.push((from, to)),
            }
        }
        for (from, to) in merged {
            if to > from {
                changes.push((from, k, false));
                changes.push((to, k, true));
            }
        }
    }
    changes.sort_unstable_by_key(|&(t, k, level)| (t, k, level));

    let mut s = String::with_capacity(64 + changes.len() * 12);
    let _ = writeln!(s, "$version rig-reports {} $end", env!("CARGO_PKG_VERSION"));
    let _ = writeln!(
        s,
        "$comment each wire of the run at bit level: idle high, 8N1 (start bit low, 8 data bits LSB first, stop bit high), from trace.jsonl $end"
    );
    for sig in &signals {
        let _ = writeln!(
            s,
            "$comment signal {} is wire {}, {} baud $end",
            sig.name, sig.wire, sig.baud
        );
    }
    if offset_ns > 0.0 {
        let _ = writeln!(
            s,
            "$comment times are run time + {} ns (the trace starts before 1 us) $end",
            offset_ns.round()
        );
    }
    let _ = writeln!(s, "$timescale 1 ns $end");
    let _ = writeln!(s, "$scope module rig $end");
    for sig in &signals {
        let _ = writeln!(s, "$var wire 1 {} {} $end", sig.code, sig.name);
    }
    let _ = writeln!(s, "$upscope $end");
    let _ = writeln!(s, "$enddefinitions $end");
    let _ = writeln!(s, "#0");
    let _ = writeln!(s, "$dumpvars");
    for sig in &signals {
        let _ = writeln!(s, "1{}", sig.code);
    }
    let _ = writeln!(s, "$end");
    let mut now = 0u64;
    for (t, k, level) in changes {
        if t != now {
            let _ = writeln!(s, "#{t}");
            now = t;
        }
        let _ = writeln!(s, "{}{}", u8::from(level), signals[k].code);
    }
    // Some idle time after the last stop bit, so decoders see it end.
    if last_ns > now {
        let _ = writeln!(s, "#{last_ns}");
    }
    s
}

/// Writes `run_dir/bus.vcd` from `trace.jsonl`, with the baud rates of `report.json`'s
/// `lines` (a missing `report.json`: every wire at 1 Mbaud). Returns the file's path.
pub fn write(run_dir: &Path) -> Result<PathBuf, Error> {
    let trace = read_trace(run_dir)?;
    let lines = match read_report(run_dir) {
        Ok(r) => r.lines,
        Err(Error::Read { source, .. }) if source.kind() == std::io::ErrorKind::NotFound => {
            Vec::new()
        }
        Err(e) => return Err(e),
    };
    let path = run_dir.join("bus.vcd");
    std::fs::write(&path, render(&trace, &lines)).map_err(|source| Error::Write {
        path: path.clone(),
        source,
    })?;
    Ok(path)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn codes_are_distinct_printable() {
        let codes: Vec<String> = (0..300).map(code).collect();
        let set: std::collections::HashSet<&String> = codes.iter().collect();
        assert_eq!(set.len(), 300);
        assert!(codes
            .iter()
            .all(|c| c.bytes().all(|b| (b'!'..=b'~').contains(&b))));
        assert_eq!(code(0), "!");
        assert_eq!(code(93), "~");
        assert_eq!(code(94), "!!");
    }

    #[test]
    fn a5_is_low_start_then_lsb_first() {
        // 0xA5 = 1010_0101: LSB first 1,0,1,0,0,1,0,1 → lows: start, bit1, bits 3-4, bit 6.
        let mut lows = Vec::new();
        low_intervals(0xA5, 0.0, 1000.0, &mut lows);
        assert_eq!(
            lows,
            vec![(0, 1000), (2000, 3000), (4000, 6000), (7000, 8000)]
        );
    }

    #[test]
    fn names_are_sigrok_safe() {
        assert_eq!(signal_name("ax12:mf1"), "ax12_mf1");
        assert_eq!(signal_name("bus"), "bus");
    }
}
