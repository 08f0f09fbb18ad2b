//! The boards' logs: as data for `logs/<node>.jsonl`, and the figures the boards logged about
//! themselves (cross-checks, never evidence).
use rig_qemu::LogLine;

/// Answer latencies (ns, guest clock) from a board's `latency q_end=<µs> a_start=<µs>` lines:
/// the board's own figure, a cross-check (taken from the lines' fields, as the reports take
/// them from `logs/<node>.jsonl`).
pub fn firmware_latency(logs: &[LogLine]) -> Vec<u64> {
    let entries: Vec<run_format::log::Entry> = logs.iter().map(log_entry).collect();
    run_format::log::guest_latencies(&entries)
}

/// A log line as `logs/<node>.jsonl` holds it.
pub fn log_entry(line: &LogLine) -> run_format::log::Entry {
    use rig_qemu::LineSource;
    run_format::log::Entry {
        host_ns: line.host_us * 1000,
        guest_ns: line.guest_us.map(|us| us * 1000),
        level: line.level.map(|l| l.as_str().to_string()),
        source: match line.source {
            LineSource::Firmware => "firmware",
            LineSource::Qemu => "qemu",
            LineSource::Malformed => "malformed",
            LineSource::Rig => "rig",
        }
        .to_string(),
        message: line.message.clone(),
        fields: line.fields.iter().cloned().collect(),
    }
}
