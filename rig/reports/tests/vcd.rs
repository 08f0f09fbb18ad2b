//! bus.vcd: one signal per wire, 8N1 at bit level. Decoded back by a tiny sampler here, and by
//! sigrok's UART decoder (a tool nobody here wrote; without `sigrok-cli` its test is ignored,
//! or fails under CI: see `build.rs`).
mod support;

use std::collections::BTreeMap;
use std::process::Command;

use rig_reports::vcd;
use support::tools::SIGROK;
use support::{seed_dir, SampleRun, LINK_BAUD};

/// A parsed VCD: signal name → level changes (ns, level), plus the header lines.
struct Vcd {
    timescale: String,
    changes: BTreeMap<String, Vec<(u64, bool)>>,
    end_ns: u64,
}

fn parse(text: &str) -> Vcd {
    let mut names = BTreeMap::new();
    let mut changes: BTreeMap<String, Vec<(u64, bool)>> = BTreeMap::new();
    let mut timescale = String::new();
    let mut now = 0u64;
    let mut in_defs = true;
    let mut tokens = text.split_whitespace().peekable();
    while let Some(tok) = tokens.next() {
        if in_defs {
            match tok {
                "$timescale" => {
                    let parts: Vec<&str> = tokens.by_ref().take_while(|t| *t != "$end").collect();
                    timescale = parts.join(" ");
                }
                "$var" => {
                    let parts: Vec<&str> = tokens.by_ref().take_while(|t| *t != "$end").collect();
                    assert_eq!(parts[0], "wire");
                    assert_eq!(parts[1], "1", "1-bit signals");
                    names.insert(parts[2].to_string(), parts[3].to_string());
                    changes.insert(parts[3].to_string(), Vec::new());
                }
                "$enddefinitions" => {
                    assert_eq!(tokens.next(), Some("$end"));
                    in_defs = false;
                }
                t if t.starts_with('$') => {
                    for t in tokens.by_ref() {
                        if t == "$end" {
                            break;
                        }
                    }
                }
                other => panic!("unexpected token {other:?} in the header"),
            }
            continue;
        }
        match tok {
            "$dumpvars" | "$end" => {}
            t if t.starts_with('#') => {
                let t: u64 = t[1..].parse().expect("a time");
                assert!(t >= now, "times go forward: {t} after {now}");
                now = t;
            }
            t if t.starts_with('0') || t.starts_with('1') => {
                let name = &names[&t[1..]];
                let list = changes.get_mut(name).unwrap();
                let level = t.starts_with('1');
                if let Some(&(_, last)) = list.last() {
                    assert_ne!(
                        last, level,
                        "{name}: a change to the level it had, at {now}"
                    );
                }
                list.push((now, level));
            }
            other => panic!("unexpected token {other:?}"),
        }
    }
    Vcd {
        timescale,
        changes,
        end_ns: now,
    }
}

impl Vcd {
    /// Level of `signal` at `t` ns.
    fn level(&self, signal: &str, t: f64) -> bool {
        let list = &self.changes[signal];
        let t = t as u64;
        match list.partition_point(|&(at, _)| at <= t) {
            0 => true,
            k => list[k - 1].1,
        }
    }

    /// A UART receiver: on each falling edge of an idle line, sample the 10 bits mid-bit;
    /// panics on a bad stop bit.
    fn uart(&self, signal: &str, baud: u32) -> Vec<u8> {
        let bit = 1e9 / f64::from(baud);
        let mut out = Vec::new();
        let mut ready_at = 0.0;
        for &(t, level) in &self.changes[signal] {
            let t = t as f64;
            if level || t < ready_at {
                continue;
            }
            assert!(
                !self.level(signal, t + 0.5 * bit),
                "{signal}: start bit at {t}"
            );
            let mut byte = 0u8;
            for k in 0..8 {
                if self.level(signal, t + (1.5 + f64::from(k)) * bit) {
                    byte |= 1 << k;
                }
            }
            assert!(
                self.level(signal, t + 9.5 * bit),
                "{signal}: stop bit of the byte at {t} ns"
            );
            out.push(byte);
            ready_at = t + 9.5 * bit;
        }
        out
    }
}

#[test]
fn each_wire_decodes_to_its_trace_bytes() {
    let (dir, run) = seed_dir();
    let path = vcd::write(dir.path()).unwrap();
    assert_eq!(path, dir.path().join("bus.vcd"));
    let vcd = parse(&std::fs::read_to_string(&path).unwrap());
    assert_eq!(vcd.timescale, "1 ns");
    assert_eq!(
        vcd.changes.keys().collect::<Vec<_>>(),
        ["ax12_mf1", "bus", "link_mf1"],
        "one signal per wire"
    );
    for (signal, wire, baud) in [
        ("bus", "bus", 1_000_000),
        ("ax12_mf1", "ax12:mf1", 1_000_000),
        ("link_mf1", "link:mf1", LINK_BAUD),
    ] {
        let expected = run.line_bytes(wire);
        assert!(!expected.is_empty());
        assert_eq!(vcd.uart(signal, baud), expected, "{signal}");
    }
    // The file ends after the last stop bit.
    let last_end = run.bytes.iter().map(|b| b.end_us).fold(0.0, f64::max);
    assert!(
        vcd.end_ns as f64 >= last_end * 1e3,
        "{} < {last_end} µs",
        vcd.end_ns
    );
}

#[test]
fn bits_sit_at_their_wire_times() {
    let mut run = SampleRun::default();
    run.send("bus", "ia", 100.0, &[0xA5], 1_000_000);
    let text = vcd::render(&to_bytes(&run), &[]);
    let vcd = parse(&text);
    // 0xA5 LSB first: start 0, then 1 0 1 0 0 1 0 1, stop 1 — 1 µs bits from 100 µs.
    assert_eq!(
        vcd.changes["bus"],
        [
            (0, true),
            (100_000, false),
            (101_000, true),
            (102_000, false),
            (103_000, true),
            (104_000, false),
            (106_000, true),
            (107_000, false),
            (108_000, true),
        ]
    );
    assert!(vcd.end_ns >= 110_000);
}

#[test]
fn a_collision_is_the_dominant_level_of_both_drivers() {
    let mut run = SampleRun::default();
    // Two drivers start together: the line carries the AND, as the hub's `line` says.
    run.send("bus", "a", 50.0, &[0xF0], 1_000_000);
    run.send("bus", "b", 50.0, &[0x3C], 1_000_000);
    for b in &mut run.bytes {
        b.line = 0xF0 & 0x3C;
        b.collided = true;
    }
    // Then two that overlap by half a character: low wherever either is low.
    run.send("bus", "a", 100.0, &[0xFF], 1_000_000);
    run.send("bus", "b", 104.5, &[0xFF], 1_000_000);
    let vcd = parse(&vcd::render(&to_bytes(&run), &[]));
    assert_eq!(vcd.uart("bus", 1_000_000)[0], 0x30);
    assert!(!vcd.level("bus", 100_500.0), "a's start bit");
    assert!(vcd.level("bus", 102_000.0), "both high");
    assert!(!vcd.level("bus", 105_000.0), "b's start bit");
}

#[test]
fn a_trace_starting_at_zero_is_shifted_and_says_so() {
    let mut run = SampleRun::default();
    run.send("bus", "ia", 0.0, &[0x55], 1_000_000);
    let text = vcd::render(&to_bytes(&run), &[]);
    assert!(text.contains("run time + 1000 ns"), "{text}");
    let vcd = parse(&text);
    assert_eq!(vcd.changes["bus"][..2], [(0, true), (1_000, false)]);
    assert_eq!(vcd.uart("bus", 1_000_000), [0x55]);
}

#[test]
fn a_bad_trace_line_is_named() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(
        dir.path().join("trace.jsonl"),
        "{\"wire\":\"bus\",\"node\":\"ia\",\"byte\":1,\"line\":1,\"start_ns\":1000,\"end_ns\":11000,\"collided\":false}\n\
         {\"wire\":\"bus\",\"node\":\"ia\",\"byte\":2,\"line\":2,\"start_ns\":11000,\"collided\":false}\n\
         {\"wire\":\"bus\",\"node\":\"ia\",\"byte\":3,\"line\":3,\"start_ns\":21000,\"end_ns\":31000,\"collided\":false}\n",
    )
    .unwrap();
    let e = vcd::write(dir.path()).unwrap_err().to_string();
    let file = dir.path().join("trace.jsonl");
    assert_eq!(e, format!("{}:2: missing field `end_ns`", file.display()));
    assert!(!dir.path().join("bus.vcd").exists());
}

fn to_bytes(run: &SampleRun) -> Vec<rig_reports::run_dir::WireByte> {
    run.bytes
        .iter()
        .map(|b| rig_reports::run_dir::WireByte {
            node: b.node.clone(),
            byte: b.byte,
            line: b.line,
            start_ns: support::ns(b.start_us),
            end_ns: support::ns(b.end_us),
            collided: b.collided,
            wire: b.wire.clone(),
        })
        .collect()
}

/// `sigrok-cli`'s UART decoder on one signal: the bytes it prints.
fn sigrok_uart(vcd: &std::path::Path, signal: &str, baud: u32) -> Vec<u8> {
    let out = Command::new(support::tool(&SIGROK))
        .arg("-I")
        .arg("vcd")
        .arg("-i")
        .arg(vcd)
        .arg("-P")
        .arg(format!("uart:rx={signal}:baudrate={baud}"))
        .arg("-A")
        .arg("uart=rx-data")
        .output()
        .expect("sigrok-cli runs");
    let stdout = String::from_utf8_lossy(&out.stdout);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "sigrok-cli failed: {stderr}");
    stdout
        .lines()
        .map(|l| {
            let hex = l
                .trim()
                .strip_prefix("uart-1:")
                .unwrap_or_else(|| panic!("unexpected sigrok line {l:?} ({stderr})"))
                .trim();
            u8::from_str_radix(hex, 16).unwrap_or_else(|_| panic!("not a hex byte: {l:?}"))
        })
        .collect()
}

#[test]
#[cfg_attr(
    missing_sigrok,
    ignore = "sigrok-cli is not installed: scripts/setup installs it (Debian package sigrok-cli)"
)]
fn sigrok_decodes_each_wire_to_its_trace_bytes() {
    support::tool(&SIGROK);
    let (dir, run) = seed_dir();
    let path = vcd::write(dir.path()).unwrap();
    if let Some(keep) = std::env::var_os("RIG_REPORTS_KEEP") {
        std::fs::copy(&path, std::path::Path::new(&keep).join("bus.vcd")).unwrap();
    }
    for (signal, wire, baud) in [
        ("bus", "bus", 1_000_000),
        ("ax12_mf1", "ax12:mf1", 1_000_000),
        ("link_mf1", "link:mf1", LINK_BAUD),
    ] {
        let expected = run.line_bytes(wire);
        assert_eq!(
            sigrok_uart(&path, signal, baud),
            expected,
            "{signal} as sigrok decodes it"
        );
    }
}
