//! The clock a time is on, and the conversions for people.
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

/// Which clock a figure is on.
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize, JsonSchema,
)]
#[serde(rename_all = "lowercase")]
pub enum Clock {
    /// The rig's one virtual clock: every QEMU board in lockstep, the lines, the plant.
    /// Measured on the wire, as a logic analyser would.
    Virtual,
    /// The host's monotonic clock: bench runs and recordings, stamped when the adapter
    /// delivered the bytes.
    Host,
    /// A board's own timer, between two instructions of its firmware: what the board says
    /// about itself, a cross-check beside the wire's figures.
    Guest,
}

impl Clock {
    /// `virtual`, `host`, `guest`.
    pub fn name(self) -> &'static str {
        match self {
            Clock::Virtual => "virtual",
            Clock::Host => "host",
            Clock::Guest => "guest",
        }
    }
}

impl std::fmt::Display for Clock {
    /// `virtual clock`, `host clock`, `guest clock`.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{} clock", self.name())
    }
}

/// `ns` in µs, for display.
pub fn us(ns: u64) -> f64 {
    ns as f64 / 1e3
}

/// `ns` in ms, for display.
pub fn ms(ns: u64) -> f64 {
    ns as f64 / 1e6
}

/// `ns` in s, for display.
pub fn s(ns: u64) -> f64 {
    ns as f64 / 1e9
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn clocks_are_named_in_json_and_for_people() {
        assert_eq!(serde_json::to_string(&Clock::Host).unwrap(), "\"host\"");
        assert_eq!(
            serde_json::from_str::<Clock>("\"virtual\"").unwrap(),
            Clock::Virtual
        );
        assert!(serde_json::from_str::<Clock>("\"wall\"").is_err());
        assert_eq!(Clock::Guest.to_string(), "guest clock");
        assert_eq!(
            (us(17_600), ms(1_500_000), s(2_000_000_000)),
            (17.6, 1.5, 2.0)
        );
    }
}
