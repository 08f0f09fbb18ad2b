//! The battery measurement: ADC counts to millivolts through the divider and the board's
//! calibration, in one place, and the low-battery alarm's hysteresis.

/// How the battery reaches the ADC pin, and how the board's measurement is corrected.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct BatteryConfig {
    /// Divider resistor from the battery to the ADC pin (Ω).
    pub divider_top_ohm: u32,
    /// Divider resistor from the ADC pin to ground (Ω).
    pub divider_bottom_ohm: u32,
    /// ADC reference voltage (mV).
    pub adc_ref_mv: u32,
    /// ADC reading at the reference voltage (a 12-bit ADC: 4095).
    pub adc_full_scale: u16,
    /// Calibration gain in parts per million (1 000 000 = none), from a bench measurement of
    /// this board against a reference meter.
    pub cal_gain_ppm: u32,
    /// Calibration offset (mV), added after the gain.
    pub cal_offset_mv: i32,
    /// The alarm goes on when the voltage falls below this (mV)...
    pub low_on_mv: u16,
    /// ...and off only once it is back above this (mV): the gap is the hysteresis, so the sag
    /// of a motor start does not make it flicker.
    pub low_off_mv: u16,
}

impl BatteryConfig {
    /// 100 kΩ over 15 kΩ (25.3 V full scale on a 3.3 V 12-bit ADC, 6.2 mV a count), no
    /// calibration, alarm below 14.8 V, cleared above 15.3 V (the 14-20 V pack).
    pub const DEFAULT: BatteryConfig = BatteryConfig {
        divider_top_ohm: 100_000,
        divider_bottom_ohm: 15_000,
        adc_ref_mv: 3_300,
        adc_full_scale: 4_095,
        cal_gain_ppm: 1_000_000,
        cal_offset_mv: 0,
        low_on_mv: 14_800,
        low_off_mv: 15_300,
    };

    /// The battery voltage (mV) for an ADC reading, saturated to `0..=u16::MAX`.
    pub fn millivolts(&self, counts: u16) -> u16 {
        let counts = u64::from(counts.min(self.adc_full_scale));
        let full = u64::from(self.adc_full_scale.max(1));
        let bottom = u64::from(self.divider_bottom_ohm.max(1));
        let ratio_num = u64::from(self.divider_top_ohm) + bottom;
        // pin mV × (top + bottom) / bottom, rounded to the nearest mV.
        let num = counts * u64::from(self.adc_ref_mv) * ratio_num;
        let den = full * bottom;
        let raw = (num + den / 2) / den;
        let cal = (raw * u64::from(self.cal_gain_ppm) + 500_000) / 1_000_000;
        let mv = cal as i64 + i64::from(self.cal_offset_mv);
        mv.clamp(0, i64::from(u16::MAX)) as u16
    }

    /// The ADC reading a battery at `mv` gives (the inverse of [`millivolts`](Self::millivolts)
    /// without calibration, rounded): what the rig's plant puts on the pin.
    pub fn counts_for(&self, mv: u32) -> u16 {
        let bottom = u64::from(self.divider_bottom_ohm.max(1));
        let num = u64::from(mv) * bottom * u64::from(self.adc_full_scale);
        let den = (u64::from(self.divider_top_ohm) + bottom) * u64::from(self.adc_ref_mv.max(1));
        ((num + den / 2) / den).min(u64::from(self.adc_full_scale)) as u16
    }

    /// The alarm after a reading of `mv`, given whether it was on.
    pub fn low_alarm(&self, was_on: bool, mv: u16) -> bool {
        if was_on {
            mv < self.low_off_mv
        } else {
            mv < self.low_on_mv
        }
    }
}

impl Default for BatteryConfig {
    fn default() -> Self {
        Self::DEFAULT
    }
}
