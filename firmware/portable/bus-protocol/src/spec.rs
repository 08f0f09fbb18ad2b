//! Renders `specs/protocol.md` from the instruction table and the hand-written template
//! `spec/protocol.template.md` (feature `std`, or tests).
//!
//! Regenerate with `just specs` (`examples/write_protocol_spec.rs`); the test
//! `spec_is_current` fails while the committed file differs.

use std::fmt::Write as _;
use std::format;
use std::string::{String, ToString};
use std::vec::Vec;

use crate::frame::{
    HEADER_LEN, MAX_FRAME, MAX_PAYLOAD, OVERHEAD, SUPPORTED_VERSIONS, SYNC0, VERSION,
};
use crate::timing::{self, LineConfig};
use crate::*;

/// The hand-written parts of the specification.
pub const TEMPLATE: &str = include_str!("../spec/protocol.template.md");

/// Hex dump with spaces, `A5 51 FF ...`.
pub fn hex(bytes: &[u8]) -> String {
    let mut s = String::new();
    for (i, b) in bytes.iter().enumerate() {
        if i > 0 {
            s.push(' ');
        }
        let _ = write!(s, "{b:02X}");
    }
    s
}

/// The seed's worked example: `Move_3_Servos(12, 12546, 0, 17, 512, 200, 38, 125, 300, 1000)`
/// broadcast by the IA.
pub fn seed_move_3_servos() -> Frame {
    Frame::new(
        Address::IA,
        Address::BROADCAST,
        MoveServos::new(1000, &[(12, 12546, 0), (17, 512, 200), (38, 125, 300)])
            .expect("valid seed vector"),
    )
}

/// Frames used as worked examples (and as fuzz seeds).
pub fn example_frames() -> Vec<(&'static str, Frame)> {
    let mf1 = Address::multi_function(1).expect("valid");
    let mf3 = Address::multi_function(3).expect("valid");
    let s17 = GlobalServoId::new(17).expect("valid");
    std::vec![
        (
            "Seed `Move_3_Servos` broadcast by the IA",
            seed_move_3_servos()
        ),
        (
            "IA polls MF board 1",
            Frame::new(Address::IA, mf1, Poll { budget: 4 })
        ),
        (
            "MF board 1 has nothing to send",
            Frame::new(mf1, Address::IA, NothingToSend {})
        ),
        (
            "IA sends MF board 1 to (1500 mm, 1000 mm)",
            Frame::new(
                Address::IA,
                mf1,
                Goto {
                    x_mm: 1500,
                    y_mm: 1000
                }
            ),
        ),
        (
            "MF board 1 acknowledges the Goto",
            Frame::new(
                mf1,
                Address::IA,
                Ack {
                    instruction: Instruction::Goto.code()
                }
            ),
        ),
        (
            "MF board 1 reports its pose",
            Frame::new(
                mf1,
                Address::IA,
                PoseReport {
                    x_mm: 250,
                    y_mm: -40,
                    theta_mrad: 1571
                }
            ),
        ),
        (
            "MF board 1 reports that AX-12 7 does not answer",
            Frame::new(
                mf1,
                Address::IA,
                ServoStatus {
                    servo: s17,
                    fault: ServoFault::NoResponse,
                    device_error: 0,
                    position: 0
                },
            ),
        ),
        (
            "MF board 3 refuses an instruction it does not know",
            Frame::new(
                mf3,
                Address::IA,
                Nack {
                    instruction: 0x7E,
                    error: NackCode::UnknownInstruction
                }
            ),
        ),
        (
            "Power board reports 16.8 V, emergency stop released, power on",
            Frame::new(
                Address::POWER,
                Address::IA,
                BatteryReport {
                    voltage_mv: 16_800,
                    estop: EstopState::Released,
                    power_on: true
                },
            ),
        ),
        (
            "IA starts the match",
            Frame::new(
                Address::IA,
                Address::BROADCAST,
                MatchStart {
                    color: TeamColor::Primary,
                    duration_s: 90
                }
            ),
        ),
    ]
}

fn offsets(fields: &[FieldInfo]) -> Vec<String> {
    let mut out = Vec::new();
    let mut fixed = 0usize;
    let stride: usize = fields.iter().filter(|f| f.repeated).map(|f| f.size).sum();
    let mut in_group = 0usize;
    for f in fields {
        if f.repeated {
            let base = fixed + in_group;
            out.push(match stride {
                1 => format!("{base} + i"),
                _ => format!("{base} + {stride}·i"),
            });
            in_group += f.size;
        } else {
            out.push(fixed.to_string());
            fixed += f.size;
        }
    }
    out
}

fn render_instruction(info: &InstructionInfo, out: &mut String) {
    let _ = writeln!(out, "### 0x{:02X} {}\n", info.code, info.name);
    let doc: Vec<&str> = info.doc.lines().map(str::trim).collect();
    let _ = writeln!(out, "{}\n", doc.join(" ").trim());
    let _ = writeln!(out, "- Sent by: {}", info.from);
    let _ = writeln!(out, "- Addressed to: {}", info.to);
    let _ = writeln!(out, "- Answer: {}", info.answer);
    if info.min_len == info.max_len {
        let unit = if info.min_len == 1 { "byte" } else { "bytes" };
        let _ = writeln!(out, "- Payload length: {} {unit}\n", info.min_len);
    } else {
        let _ = writeln!(
            out,
            "- Payload length: {}..={} bytes\n",
            info.min_len, info.max_len
        );
    }
    if info.fields.is_empty() {
        let _ = writeln!(out, "No payload.\n");
        return;
    }
    let _ = writeln!(out, "| offset | field | type | size | unit | description |");
    let _ = writeln!(out, "|---|---|---|---|---|---|");
    for (f, off) in info.fields.iter().zip(offsets(info.fields)) {
        let name = if f.repeated {
            format!("{}\\[i\\]", f.name)
        } else {
            f.name.to_string()
        };
        let _ = writeln!(
            out,
            "| {off} | `{name}` | `{}` | {} | {} | {} |",
            f.ty, f.size, f.unit, f.doc
        );
    }
    let _ = writeln!(out);
    for f in info.fields.iter().filter(|f| !f.values.is_empty()) {
        let _ = writeln!(out, "`{}` values:\n", f.name);
        for (code, name, doc) in f.values {
            let _ = writeln!(out, "- {code} = `{name}`: {}", doc.trim());
        }
        let _ = writeln!(out);
    }
}

fn summary() -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "| code | instruction | payload bytes | sent by | addressed to | answer |"
    );
    let _ = writeln!(s, "|---|---|---|---|---|---|");
    for i in INSTRUCTIONS {
        let len = if i.min_len == i.max_len {
            i.min_len.to_string()
        } else {
            format!("{}..={}", i.min_len, i.max_len)
        };
        let _ = writeln!(
            s,
            "| 0x{:02X} | [{}](#0x{:02x}-{}) | {len} | {} | {} | {} |",
            i.code,
            i.name,
            i.code,
            i.name.to_lowercase(),
            i.from,
            i.to,
            i.answer
        );
    }
    s
}

fn constants() -> String {
    let l = LineConfig::default();
    let mut s = String::new();
    let _ = writeln!(s, "| constant | value |");
    let _ = writeln!(s, "|---|---|");
    let _ = writeln!(s, "| sync byte 0 | `0x{SYNC0:02X}` |");
    let _ = writeln!(
        s,
        "| sync byte 1 | `0x50 \\| version` (this version: `0x{:02X}`) |",
        crate::frame::sync1(VERSION)
    );
    let _ = writeln!(s, "| protocol version written | {VERSION} |");
    let _ = writeln!(s, "| versions decoded | {SUPPORTED_VERSIONS:?} |");
    let _ = writeln!(s, "| header length | {HEADER_LEN} bytes |");
    let _ = writeln!(s, "| overhead (header + CRC) | {OVERHEAD} bytes |");
    let _ = writeln!(s, "| maximum payload | {MAX_PAYLOAD} bytes |");
    let _ = writeln!(s, "| maximum frame | {MAX_FRAME} bytes |");
    let _ = writeln!(
        s,
        "| maximum frame wire time at 1 Mbaud | {} µs |",
        l.frame_time_ns(MAX_PAYLOAD) / 1000
    );
    let _ = writeln!(s, "| maximum servos per `MoveServos` | {MAX_MOVE_SERVOS} |");
    let _ = writeln!(s, "| log chunk size | {LOG_CHUNK_SIZE} bytes |");
    let _ = writeln!(
        s,
        "| CRC check value (`\"123456789\"`) | `0x{:04X}` |",
        crc16(b"123456789")
    );
    s
}

fn timing_table() -> String {
    let l = LineConfig::default();
    let mut s = String::new();
    let _ = writeln!(s, "| rule | value | at 1 Mbaud 8N1 |");
    let _ = writeln!(s, "|---|---|---|");
    let _ = writeln!(
        s,
        "| character time | {} bits | {} µs |",
        l.bits_per_char(),
        l.char_time_us()
    );
    let _ = writeln!(
        s,
        "| max gap between two bytes of one frame (`MAX_INTRA_FRAME_GAP_CHARS`) | {} characters | {} µs |",
        timing::MAX_INTRA_FRAME_GAP_CHARS,
        l.chars_time_ns(timing::MAX_INTRA_FRAME_GAP_CHARS) / 1000
    );
    let _ = writeln!(
        s,
        "| idle timeout: a partial frame is truncated (`IDLE_TIMEOUT_CHARS`) | {} characters | {} µs |",
        timing::IDLE_TIMEOUT_CHARS,
        l.idle_timeout_ns() / 1000
    );
    let _ = writeln!(
        s,
        "| minimum silence between frames (`INTER_FRAME_SILENCE_CHARS`) | {} characters | {} µs |",
        timing::INTER_FRAME_SILENCE_CHARS,
        l.inter_frame_silence_ns() / 1000
    );
    let _ = writeln!(
        s,
        "| answer window: the addressee starts answering within (`ANSWER_WINDOW_US`) | {} µs | {} µs |",
        timing::ANSWER_WINDOW_US,
        timing::ANSWER_WINDOW_US
    );
    let _ = writeln!(
        s,
        "| poll cycle (`POLL_CYCLE_US`) | {} µs | {} µs |",
        timing::POLL_CYCLE_US,
        timing::POLL_CYCLE_US
    );
    let _ = writeln!(
        s,
        "| maximum frames per poll (`MAX_POLL_BUDGET`) | {} | |",
        timing::MAX_POLL_BUDGET
    );
    let _ = writeln!(
        s,
        "| timeouts before a board is reported absent (`ABSENT_AFTER_TIMEOUTS`) | {} | |",
        timing::ABSENT_AFTER_TIMEOUTS
    );
    s
}

fn examples() -> String {
    let mut s = String::new();
    for (title, frame) in example_frames() {
        let bytes = frame.to_bytes().expect("examples encode");
        let _ = writeln!(s, "**{title}** ({} bytes):\n", bytes.len());
        let _ = writeln!(s, "```text\n{}\n```\n", hex(&bytes));
        let _ = writeln!(s, "Trace line: `{frame}`\n");
    }
    s
}

/// Renders the whole specification.
pub fn render_markdown() -> String {
    let mut details = String::new();
    for i in INSTRUCTIONS {
        render_instruction(i, &mut details);
    }
    TEMPLATE
        .replace("{{CONSTANTS}}", constants().trim_end())
        .replace("{{TIMING}}", timing_table().trim_end())
        .replace("{{INSTRUCTION_SUMMARY}}", summary().trim_end())
        .replace("{{INSTRUCTIONS}}", details.trim_end())
        .replace("{{EXAMPLES}}", examples().trim_end())
}

#[cfg(test)]
mod tests {
    use super::*;

    const SPEC_PATH: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../../../specs/protocol.md");

    /// The committed spec is what `just specs` (`examples/write_protocol_spec.rs`) writes.
    #[test]
    fn spec_is_current() {
        let rendered = render_markdown();
        let current = std::fs::read_to_string(SPEC_PATH).unwrap_or_default();
        assert!(
            current == rendered,
            "specs/protocol.md is out of date with the instruction table or the template; \
             regenerate it with `just specs` and review the diff"
        );
    }

    #[test]
    fn template_placeholders_are_all_used() {
        let r = render_markdown();
        assert!(
            !r.contains("{{"),
            "unknown placeholder left in the template"
        );
        for i in INSTRUCTIONS {
            assert!(r.contains(&format!("### 0x{:02X} {}", i.code, i.name)));
        }
    }
}
