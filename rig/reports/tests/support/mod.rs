//! A hand-made run directory, as the scenario runner would leave it, for the report tests.
//!
//! [`SampleRun::seed`] builds a small seed-like run: an emulated IA polling two MF boards on
//! the RS485 bus, one `MoveServos` order, the MF boards' answers, AX-12 instructions on board
//! 1's AX-12 bus and PWM messages on its I/O link, servo positions, logs with latency lines and
//! a report with a failed expectation. Each wire's bytes are laid out back to back at the wire's
//! baud rate, as the hub lays them.
//!
//! [`tool`] finds an external tool a test checks our outputs with (see [`tools`]).
#![allow(dead_code)]

pub mod tools;

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use serde_json::json;

/// Where `tool` is, for a test that needs it. Outside CI `build.rs` has the test `#[ignore]`d
/// when the tool is missing, so this panics only under CI (or with `--include-ignored`), with
/// the message naming the tool and how to install it: a missing tool never passes silently.
#[track_caller]
pub fn tool(tool: &tools::Tool) -> PathBuf {
    tool.find().unwrap_or_else(|| panic!("{}", tool.missing))
}

/// One wire byte (as `trace.jsonl` holds it).
#[derive(Debug, Clone)]
pub struct Byte {
    pub wire: String,
    pub node: String,
    pub byte: u8,
    pub line: u8,
    pub start_us: f64,
    pub end_us: f64,
    pub collided: bool,
}

/// A run directory being built.
#[derive(Debug, Default, Clone)]
pub struct SampleRun {
    pub bytes: Vec<Byte>,
    pub frames: Vec<serde_json::Value>,
    pub servos: Vec<(u64, u8, u16)>,
    pub logs: Vec<(String, Vec<String>)>,
    /// `logs/<node>.jsonl`: the same logs as data (the lines with named values).
    pub log_entries: Vec<(String, Vec<serde_json::Value>)>,
    pub report: serde_json::Value,
}

/// `us` in whole ns, as the run format stores times.
pub fn ns(us: f64) -> u64 {
    (us * 1e3).round() as u64
}

/// µs per 8N1 character at `baud`.
pub fn char_us(baud: u32) -> f64 {
    10e6 / f64::from(baud)
}

/// Baud rate of the sample's I/O link.
pub const LINK_BAUD: u32 = 115_200;

/// A `MoveServos` broadcast from the IA, encoded by the protocol crate (the reports decode the
/// order from a frame's bytes).
pub fn move_servos(time_ms: u16, servos: &[(u8, u16, u16)]) -> Vec<u8> {
    use bus_protocol::{instructions::MoveServos, Address, Frame};
    let order = MoveServos::new(time_ms, servos).expect("valid servo ids");
    Frame::new(Address::IA, Address::BROADCAST, order)
        .to_bytes()
        .expect("fits a frame")
        .to_vec()
}

impl SampleRun {
    /// Puts `bytes` from `node` on `wire` back to back from `at_us`; returns the end, µs.
    pub fn send(&mut self, wire: &str, node: &str, at_us: f64, bytes: &[u8], baud: u32) -> f64 {
        let c = char_us(baud);
        for (k, &b) in bytes.iter().enumerate() {
            self.bytes.push(Byte {
                wire: wire.into(),
                node: node.into(),
                byte: b,
                line: b,
                start_us: at_us + k as f64 * c,
                end_us: at_us + (k + 1) as f64 * c,
                collided: false,
            });
        }
        at_us + bytes.len() as f64 * c
    }

    /// `send` plus its decoded frame in `frames.jsonl`.
    #[allow(clippy::too_many_arguments)]
    pub fn frame(
        &mut self,
        wire: &str,
        node: &str,
        at_us: f64,
        bytes: &[u8],
        src: Option<u8>,
        dst: Option<u8>,
        text: &str,
    ) -> f64 {
        let end = self.send(wire, node, at_us, bytes, 1_000_000);
        self.frames.push(json!({
            "node": node, "start_ns": ns(at_us), "end_ns": ns(end), "src": src, "dst": dst,
            "text": text, "error": src.is_none(), "wire": wire, "bytes": bytes,
        }));
        end
    }

    /// The seed-like sample run.
    pub fn seed() -> SampleRun {
        SampleRun::polling(6)
    }

    /// The sample run with `cycles` poll cycles of 1 ms (the order goes out after the third).
    pub fn polling(cycles: u16) -> SampleRun {
        let mut r = SampleRun::default();
        let mut t = 2_000.0;
        let mut mf1_log =
            vec!["   0.000000 INFO  mf board 1 up (servos 10-15 PWM, 16-19 AX-12)".to_string()];
        let mut mf3_log = vec!["   0.000000 INFO  mf board 3 up".to_string()];
        let (mut mf1_entries, mut mf3_entries) = (Vec::new(), Vec::new());
        for cycle in 0..cycles {
            for (addr, node, log) in [(1u8, "mf1", &mut mf1_log), (3, "mf3", &mut mf3_log)] {
                let entries = if addr == 1 {
                    &mut mf1_entries
                } else {
                    &mut mf3_entries
                };
                let q_end = r.frame(
                    "bus",
                    "ia",
                    t,
                    &[
                        0xA5,
                        0x51,
                        0x00,
                        addr,
                        0x01,
                        0x00,
                        0x3C ^ addr,
                        0x7E ^ cycle as u8,
                    ],
                    Some(0),
                    Some(addr),
                    "GetStatus",
                );
                let answer_at = q_end + 18.0 + f64::from(addr) + f64::from(cycle % 8);
                r.frame(
                    "bus",
                    node,
                    answer_at,
                    &[
                        0xA5,
                        0x51,
                        addr,
                        0x00,
                        0x81,
                        0x02,
                        0x00,
                        cycle as u8,
                        0x5A,
                        0xC3 ^ cycle as u8,
                    ],
                    Some(addr),
                    Some(0),
                    &format!("Status ok uptime={cycle}"),
                );
                // As the runner pairs them: the answer carries its latency on the wire.
                r.frames.last_mut().expect("the answer")["latency_ns"] =
                    json!(ns(answer_at) - ns(q_end));
                let guest_q = 1_000 * u64::from(cycle) + 300;
                let guest_a = guest_q + 17 + u64::from(addr) + u64::from(cycle % 3);
                log.push(format!(
                    "{:>4}.{:06} INFO  latency q_end={guest_q} a_start={guest_a}",
                    guest_q / 1_000_000,
                    guest_q % 1_000_000,
                ));
                entries.push(json!({
                    "host_ns": guest_q * 1000, "guest_ns": guest_q * 1000, "level": "INFO",
                    "source": "firmware", "message": format!("latency q_end={guest_q} a_start={guest_a}"),
                    "fields": {"q_end": guest_q.to_string(), "a_start": guest_a.to_string()},
                }));
                t += 500.0;
            }
            if cycle == 2 {
                // The order, broadcast.
                let end = r.frame(
                    "bus",
                    "ia",
                    t,
                    &move_servos(5, &[(12, 12546, 0), (17, 512, 200)]),
                    Some(0),
                    Some(0xFF),
                    "MoveServos 5ms [12→12546 τ0, 17→512 τ200]",
                );
                // Board 1 drives its AX-12 (ID 7) and its PWM output 2 over the I/O link.
                r.send(
                    "ax12:mf1",
                    "mf1",
                    end + 40.0,
                    &[0xFF, 0xFF, 0x07, 0x05, 0x03, 0x1E, 0x00, 0x02, 0xD0],
                    1_000_000,
                );
                r.send(
                    "ax12:mf1",
                    "ax12",
                    end + 160.0,
                    &[0xFF, 0xFF, 0x07, 0x02, 0x00, 0xF6],
                    1_000_000,
                );
                r.send(
                    "link:mf1",
                    "mf1",
                    end + 60.0,
                    &[0x7E, 0x02, 0x31, 0x02, 0x7E],
                    LINK_BAUD,
                );
                mf1_log.push("   0.002600 WARN  servo 12: slow PWM frame".into());
                t += 500.0;
            }
        }
        // One garbage frame from the IA (a raw stimulus) and its decode error.
        let end = r.send("bus", "ia", t, &[0x00, 0xFF, 0x13], 1_000_000);
        r.frames.push(json!({
            "node": "ia", "start_ns": ns(t), "end_ns": ns(end), "src": null, "dst": null,
            "text": "garbage: 3 bytes before a sync", "error": true, "wire": "bus",
        }));
        // Servo positions on change: 12 and 17 move after the order (from 5.2 ms), 10 never.
        for (id, from, to) in [(12u8, 15_000u16, 12_546u16), (17, 200, 512)] {
            r.servos.push((0, id, from));
            for k in 1..=10u16 {
                let p = i32::from(from) + (i32::from(to) - i32::from(from)) * i32::from(k) / 10;
                r.servos.push((5_200 + 520 * u64::from(k), id, p as u16));
            }
        }
        r.servos.push((0, 10, 15_000));
        r.servos.sort_unstable();
        r.logs = vec![("mf1".into(), mf1_log), ("mf3".into(), mf3_log)];
        r.log_entries = vec![("mf1".into(), mf1_entries), ("mf3".into(), mf3_entries)];
        r.report = json!({
            "format_version": run_format::FORMAT_VERSION,
            "scenario": "sample-seed",
            "passed": false,
            "interrupted": false,
            "assertions": [
                {"name": "servo 12 reaches 12546 in 5 ms ± 5 %", "passed": true, "measured": 5.2, "limit": [4.75, 5.25], "unit": "ms"},
                {"name": "servo 17 reaches 512 in 5 ms ± 5 %", "passed": false, "measured": 5.61, "limit": [4.75, 5.25], "unit": "ms"},
                {"name": "stimulus 0: servos arrive within 20 ms of each other", "passed": true, "measured": 0.41, "limit": 20.0, "unit": "ms"},
                {"name": "servo 10 does not move", "passed": true, "measured": 0, "limit": 5, "unit": "steps of 0.1 µs"},
                {"name": "no decode errors on the bus", "passed": false, "measured": 1, "limit": 0},
                {"name": "mf1: answer latency < 500 µs (virtual clock, on the wire)", "passed": true, "measured": 22.0, "limit": 500.0, "unit": "µs"},
                {"name": "servo <x> & \"quotes\"", "passed": true, "measured": null, "limit": null},
            ],
            "latency": {
                "mf1": {"clock": "virtual", "count": 6, "min_ns": 18_000, "median_ns": 19_000, "p99_ns": 22_000, "max_ns": 22_000},
                "mf3": {"clock": "virtual", "count": 6, "min_ns": 20_000, "median_ns": 21_000, "p99_ns": 22_000, "max_ns": 22_000},
            },
            "firmware_latency": {
                "mf1": {"clock": "guest", "count": 6, "min_ns": 17_000, "median_ns": 18_000, "p99_ns": 21_000, "max_ns": 21_000},
                "mf3": {"clock": "guest", "count": 6, "min_ns": 19_000, "median_ns": 20_000, "p99_ns": 21_000, "max_ns": 21_000},
            },
            "clock": {"clock": "virtual", "resolution_ns": 8, "quantum_ns": 10000, "delivery_error_max_ns": 120,
                      "run_ns": 12_000_000, "wall_ns": 50_000_000, "real_time_factor": 0.24},
            "warnings": ["specs/sample.toml:20:11: servo 10: `initial = 12000`, but ..."],
            "bus": {"frames": 25, "decode_errors": 1, "collisions": 0, "timeouts": 0,
                    "timeouts_by_address": {}, "polls": 12, "absent": [], "discovery_ns": 1_500_000},
            "arrivals": [{"stimulus": 0, "servos": [{"id": 12, "destination": 12546, "after_ns": 5_200_000}, {"id": 17, "destination": 512, "after_ns": 5_610_000}]}],
            "drift_pct": {"mf1": -5.1},
            "lines": [{"name": "bus", "baud": 1_000_000}, {"name": "ax12:mf1", "baud": 1_000_000}, {"name": "link:mf1", "baud": LINK_BAUD}],
            "something_new": {"the": "readers ignore it"},
        });
        r
    }

    /// Writes the run directory into `dir`.
    pub fn write(&self, dir: &Path) -> PathBuf {
        std::fs::create_dir_all(dir.join("logs")).unwrap();
        let mut trace = String::new();
        let mut bytes = self.bytes.clone();
        // The runner writes bytes in wire-end order.
        bytes.sort_by(|a, b| a.end_us.total_cmp(&b.end_us));
        for b in &bytes {
            let row = json!({
                "wire": b.wire, "node": b.node, "byte": b.byte, "line": b.line,
                "start_ns": ns(b.start_us), "end_ns": ns(b.end_us), "collided": b.collided,
            });
            writeln!(trace, "{row}").unwrap();
        }
        std::fs::write(dir.join("trace.jsonl"), trace).unwrap();
        let mut frames = self.frames.clone();
        frames.sort_by_key(|f| f["start_ns"].as_u64().unwrap());
        let frames: String = frames.iter().map(|f| format!("{f}\n")).collect();
        std::fs::write(dir.join("frames.jsonl"), frames).unwrap();
        let mut csv = String::from("t_us,id,position\n");
        for (t, id, p) in &self.servos {
            writeln!(csv, "{t},{id},{p}").unwrap();
        }
        std::fs::write(dir.join("servos.csv"), csv).unwrap();
        for (node, lines) in &self.logs {
            let text: String = lines.iter().map(|l| format!("{l}\n")).collect();
            std::fs::write(dir.join(format!("logs/{node}.log")), text).unwrap();
        }
        for (node, entries) in &self.log_entries {
            let text: String = entries.iter().map(|e| format!("{e}\n")).collect();
            std::fs::write(dir.join(format!("logs/{node}.jsonl")), text).unwrap();
        }
        std::fs::write(
            dir.join("report.json"),
            serde_json::to_string_pretty(&self.report).unwrap(),
        )
        .unwrap();
        dir.to_path_buf()
    }

    /// The bytes receivers saw on `wire` (`line` values), in wire order.
    pub fn line_bytes(&self, wire: &str) -> Vec<u8> {
        let mut bytes: Vec<&Byte> = self.bytes.iter().filter(|b| b.wire == wire).collect();
        bytes.sort_by(|a, b| a.start_us.total_cmp(&b.start_us));
        bytes.iter().map(|b| b.line).collect()
    }
}

/// A new temporary directory holding the seed sample run.
pub fn seed_dir() -> (tempfile::TempDir, SampleRun) {
    let dir = tempfile::tempdir().unwrap();
    let run = SampleRun::seed();
    run.write(dir.path());
    (dir, run)
}
