//! `logs/<node>.jsonl`: a board's log as data, one JSON object a line, beside the text of
//! `logs/<node>.log` (for people). Each firmware line carries its defmt statement's named
//! values ([`Entry::fields`]), so a reader takes a figure from its field, never by parsing the
//! message text.
use std::collections::BTreeMap;

use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

/// One log line.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
pub struct Entry {
    /// When the rig read it, ns of host time since the board was started.
    pub host_ns: u64,
    /// The firmware's own timestamp, ns of the board's clock since reset (firmware lines).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub guest_ns: Option<u64>,
    /// `TRACE` .. `ERROR` (firmware lines).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub level: Option<String>,
    /// `firmware`, `qemu` (QEMU's own output), `malformed` (bytes that are no defmt frame),
    /// `rig` (a note of the rig's: where a log read through a probe stopped).
    pub source: String,
    /// The message as defmt displays it.
    pub message: String,
    /// The statement's named values: each format parameter that follows a `key=`
    /// (`latency q_end={=u64} a_start={=u64}` gives `q_end` and `a_start`), as defmt
    /// displays it.
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub fields: BTreeMap<String, String>,
}

impl Entry {
    /// The statement's first word (`latency`, `motion`, `boot`): what kind of line it is.
    pub fn tag(&self) -> &str {
        self.message.split_whitespace().next().unwrap_or("")
    }

    /// The named value `key` as an integer.
    pub fn field_u64(&self, key: &str) -> Option<u64> {
        self.fields.get(key)?.parse().ok()
    }

    /// The named value `key` as a number.
    pub fn field_f64(&self, key: &str) -> Option<f64> {
        self.fields.get(key)?.parse().ok()
    }
}

/// A board's answer latencies by its own timer (ns of its clock), from its
/// `latency q_end=<µs> a_start=<µs>` lines: the board's own figure, a cross-check of the
/// wire's.
pub fn guest_latencies(entries: &[Entry]) -> Vec<u64> {
    entries
        .iter()
        .filter(|e| e.tag() == "latency")
        .filter_map(|e| {
            let q_end = e.field_u64("q_end")?;
            Some(e.field_u64("a_start")?.checked_sub(q_end)? * 1000)
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn entry(message: &str, fields: &[(&str, &str)]) -> Entry {
        Entry {
            host_ns: 0,
            guest_ns: Some(0),
            level: Some("INFO".into()),
            source: "firmware".into(),
            message: message.into(),
            fields: fields
                .iter()
                .map(|(k, v)| (k.to_string(), v.to_string()))
                .collect(),
        }
    }

    #[test]
    fn latencies_come_from_the_fields_not_the_text() {
        let entries = [
            entry(
                "latency q_end=300 a_start=318",
                &[("q_end", "300"), ("a_start", "318")],
            ),
            // The text alone is not read.
            entry("latency q_end=1 a_start=2", &[]),
            entry("motion state=idle", &[("state", "idle")]),
            // A board whose clock went backwards gives no figure, not a huge one.
            entry("latency", &[("q_end", "50"), ("a_start", "40")]),
        ];
        assert_eq!(guest_latencies(&entries), [18_000]);
    }
}
