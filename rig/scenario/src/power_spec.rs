//! The `[power]` table of a scenario: the battery pack and the emergency-stop button around
//! the power board, as the plant plays them (`crate::power_plant`).
//!
//! The board's divider and ADC are stated here as its schematic gives them, not taken from the
//! firmware's `board_logic::power::BatteryConfig`: the plant turns the pack's voltage into ADC
//! counts with these, so a wrong divider or a units bug in the firmware shows up as a
//! disagreement between the voltage the board reports and the pack's.
use serde::Deserialize;

/// The `[power]` table.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PowerSpec {
    /// The power board's bus address (the node whose image is `power`): 16.
    #[serde(default = "default_board")]
    pub board: u8,
    /// The pack's open-circuit voltage (mV), 14 000 to 20 000 for the robot's pack.
    #[serde(default = "default_battery_mv")]
    pub battery_mv: u32,
    /// The pack's internal resistance (mΩ): the voltage sags by this times the motors'
    /// current.
    #[serde(default = "default_internal_mohm")]
    pub internal_mohm: u32,
    /// The board's divider: battery to ADC pin (Ω).
    #[serde(default = "default_divider_top")]
    pub divider_top_ohm: u32,
    /// The board's divider: ADC pin to ground (Ω).
    #[serde(default = "default_divider_bottom")]
    pub divider_bottom_ohm: u32,
    /// The ADC's reference (mV); it reads 4095 there.
    #[serde(default = "default_adc_ref")]
    pub adc_ref_mv: u32,
    /// The emergency-stop button's changes, in time order.
    #[serde(default)]
    pub estop: Vec<EstopChange>,
}

/// The e-stop button changes `at_ms` after the scenario's time zero.
#[derive(Debug, Clone, Copy, Deserialize, PartialEq, Eq)]
#[serde(deny_unknown_fields)]
pub struct EstopChange {
    /// When (ms after the scenario starts: the emulated IA's discovery end, or the boot).
    pub at_ms: u64,
    /// Pressed (`true`) or released.
    pub pressed: bool,
}

fn default_board() -> u8 {
    bus_protocol::Address::POWER.raw()
}
fn default_battery_mv() -> u32 {
    16_800
}
fn default_internal_mohm() -> u32 {
    60
}
fn default_divider_top() -> u32 {
    100_000
}
fn default_divider_bottom() -> u32 {
    15_000
}
fn default_adc_ref() -> u32 {
    3_300
}

/// Full scale of the board's 12-bit ADC.
pub const ADC_FULL_SCALE: u16 = 4095;

impl PowerSpec {
    /// The ADC counts the pin reads with the pack at `mv` (the divider, the reference, the
    /// 12-bit converter rounding down as a SAR ADC does).
    pub fn adc_counts(&self, mv: f64) -> u16 {
        let pin_mv = mv * f64::from(self.divider_bottom_ohm)
            / f64::from(self.divider_top_ohm + self.divider_bottom_ohm);
        let counts = pin_mv / f64::from(self.adc_ref_mv) * f64::from(ADC_FULL_SCALE);
        counts.clamp(0.0, f64::from(ADC_FULL_SCALE)) as u16
    }

    /// The pack's voltage (mV) while the motors draw `amps`.
    pub fn terminal_mv(&self, amps: f64) -> f64 {
        (f64::from(self.battery_mv) - amps.max(0.0) * f64::from(self.internal_mohm)).max(0.0)
    }

    /// What makes no sense, with the field to point at.
    pub fn problem(&self, boards: &[u8]) -> Option<(&'static str, String)> {
        if self.board != default_board() {
            return Some((
                "board",
                format!(
                    "power: board = {}: the power board's address is fixed, {}",
                    self.board,
                    default_board()
                ),
            ));
        }
        if !boards.contains(&self.board) {
            return Some((
                "board",
                format!(
                    "power: there is no board at address {} (add a node with firmware = \"power\", address = {})",
                    self.board, self.board
                ),
            ));
        }
        if !(10_000..=30_000).contains(&self.battery_mv) {
            return Some((
                "battery_mv",
                format!(
                    "power: battery_mv = {}: the robot's pack is 14 000 to 20 000 mV (mV, not V?)",
                    self.battery_mv
                ),
            ));
        }
        if self.divider_bottom_ohm == 0 || self.adc_ref_mv == 0 {
            return Some((
                "divider_bottom_ohm",
                "power: the divider's bottom resistor and the ADC reference must be above 0".into(),
            ));
        }
        if let Some(w) = self.estop.windows(2).find(|w| w[1].at_ms < w[0].at_ms) {
            return Some((
                "estop",
                format!(
                    "power: estop change at {} ms comes after one at {} ms: list them in time order",
                    w[0].at_ms, w[1].at_ms
                ),
            ));
        }
        None
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn spec() -> PowerSpec {
        toml::from_str("").unwrap()
    }

    #[test]
    fn the_pin_reads_the_pack_through_the_divider() {
        let s = spec();
        // 16.8 V × 15/115 = 2.191 V on the pin: 2719.6 counts, read as 2719.
        assert_eq!(s.adc_counts(16_800.0), 2719);
        assert_eq!(s.adc_counts(0.0), 0);
        assert_eq!(s.adc_counts(40_000.0), ADC_FULL_SCALE, "saturates");
        // 60 mΩ × 10 A = 0.6 V of sag.
        assert_eq!(s.terminal_mv(10.0), 16_200.0);
    }

    #[test]
    fn nonsense_is_refused_naming_the_field() {
        let s = spec();
        assert_eq!(s.problem(&[16]), None);
        assert_eq!(s.problem(&[1]).map(|p| p.0), Some("board"));
        let volts = PowerSpec {
            battery_mv: 16,
            ..spec()
        };
        assert_eq!(volts.problem(&[16]).map(|p| p.0), Some("battery_mv"));
        let order = PowerSpec {
            estop: vec![
                EstopChange {
                    at_ms: 10,
                    pressed: true,
                },
                EstopChange {
                    at_ms: 5,
                    pressed: false,
                },
            ],
            ..spec()
        };
        assert_eq!(order.problem(&[16]).map(|p| p.0), Some("estop"));
    }
}
