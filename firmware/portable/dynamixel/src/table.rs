//! The AX-12 control table, as data.

/// Where a register lives.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum Area {
    /// Non-volatile, kept across power cycles.
    Eeprom,
    /// Volatile, reset to its default at power-up.
    Ram,
}

/// Access rights.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum Access {
    /// Read only.
    R,
    /// Read and write.
    RW,
}

/// One register of the control table.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct Register {
    /// Name as in the AX-12 manual.
    pub name: &'static str,
    /// Address of the (low) byte.
    pub address: u8,
    /// Size in bytes: 1, or 2 (little-endian, low byte at `address`).
    pub size: u8,
    /// EEPROM or RAM.
    pub area: Area,
    /// Factory default (0 for measured values, which the servo updates itself).
    pub default: u16,
    /// Access.
    pub access: Access,
}

/// Size of the control table image (addresses 0..=49).
pub const CONTROL_TABLE_SIZE: usize = 50;

/// Register addresses.
pub mod addr {
    #![allow(missing_docs)]
    pub const MODEL_NUMBER: u8 = 0;
    pub const FIRMWARE_VERSION: u8 = 2;
    pub const ID: u8 = 3;
    pub const BAUD_RATE: u8 = 4;
    pub const RETURN_DELAY_TIME: u8 = 5;
    pub const CW_ANGLE_LIMIT: u8 = 6;
    pub const CCW_ANGLE_LIMIT: u8 = 8;
    pub const HIGHEST_LIMIT_TEMPERATURE: u8 = 11;
    pub const LOWEST_LIMIT_VOLTAGE: u8 = 12;
    pub const HIGHEST_LIMIT_VOLTAGE: u8 = 13;
    pub const MAX_TORQUE: u8 = 14;
    pub const STATUS_RETURN_LEVEL: u8 = 16;
    pub const ALARM_LED: u8 = 17;
    pub const ALARM_SHUTDOWN: u8 = 18;
    pub const TORQUE_ENABLE: u8 = 24;
    pub const LED: u8 = 25;
    pub const CW_COMPLIANCE_MARGIN: u8 = 26;
    pub const CCW_COMPLIANCE_MARGIN: u8 = 27;
    pub const CW_COMPLIANCE_SLOPE: u8 = 28;
    pub const CCW_COMPLIANCE_SLOPE: u8 = 29;
    pub const GOAL_POSITION: u8 = 30;
    pub const MOVING_SPEED: u8 = 32;
    pub const TORQUE_LIMIT: u8 = 34;
    pub const PRESENT_POSITION: u8 = 36;
    pub const PRESENT_SPEED: u8 = 38;
    pub const PRESENT_LOAD: u8 = 40;
    pub const PRESENT_VOLTAGE: u8 = 42;
    pub const PRESENT_TEMPERATURE: u8 = 43;
    pub const REGISTERED: u8 = 44;
    pub const MOVING: u8 = 46;
    pub const LOCK: u8 = 47;
    pub const PUNCH: u8 = 48;
}

const fn reg(
    name: &'static str,
    address: u8,
    size: u8,
    area: Area,
    default: u16,
    access: Access,
) -> Register {
    Register {
        name,
        address,
        size,
        area,
        default,
        access,
    }
}

use Access::{R, RW};
use Area::{Eeprom, Ram};

/// The AX-12(A) control table, in address order.
pub const AX12_CONTROL_TABLE: &[Register] = &[
    reg("Model Number", 0, 2, Eeprom, 12, R),
    reg("Version of Firmware", 2, 1, Eeprom, 24, R),
    reg("ID", 3, 1, Eeprom, 1, RW),
    // 1 = 1 Mbps (baud = 2 000 000 / (value + 1)).
    reg("Baud Rate", 4, 1, Eeprom, 1, RW),
    // Units of 2 µs: 250 = 500 µs.
    reg("Return Delay Time", 5, 1, Eeprom, 250, RW),
    reg("CW Angle Limit", 6, 2, Eeprom, 0, RW),
    reg("CCW Angle Limit", 8, 2, Eeprom, 1023, RW),
    // °C.
    reg("Highest Limit Temperature", 11, 1, Eeprom, 70, RW),
    // 0.1 V units.
    reg("Lowest Limit Voltage", 12, 1, Eeprom, 60, RW),
    reg("Highest Limit Voltage", 13, 1, Eeprom, 140, RW),
    reg("Max Torque", 14, 2, Eeprom, 1023, RW),
    // 0 = PING only, 1 = PING and READ, 2 = all.
    reg("Status Return Level", 16, 1, Eeprom, 2, RW),
    reg("Alarm LED", 17, 1, Eeprom, 36, RW),
    reg("Alarm Shutdown", 18, 1, Eeprom, 36, RW),
    reg("Torque Enable", 24, 1, Ram, 0, RW),
    reg("LED", 25, 1, Ram, 0, RW),
    reg("CW Compliance Margin", 26, 1, Ram, 1, RW),
    reg("CCW Compliance Margin", 27, 1, Ram, 1, RW),
    reg("CW Compliance Slope", 28, 1, Ram, 32, RW),
    reg("CCW Compliance Slope", 29, 1, Ram, 32, RW),
    reg("Goal Position", 30, 2, Ram, 0, RW),
    // 0 = maximum speed, no speed control; ≈ 0.111 rpm per unit.
    reg("Moving Speed", 32, 2, Ram, 0, RW),
    // Initialised from Max Torque at power-up.
    reg("Torque Limit", 34, 2, Ram, 1023, RW),
    // 0..=1023 over 300°.
    reg("Present Position", 36, 2, Ram, 0, R),
    reg("Present Speed", 38, 2, Ram, 0, R),
    reg("Present Load", 40, 2, Ram, 0, R),
    // 0.1 V units.
    reg("Present Voltage", 42, 1, Ram, 0, R),
    // °C.
    reg("Present Temperature", 43, 1, Ram, 0, R),
    reg("Registered", 44, 1, Ram, 0, R),
    reg("Moving", 46, 1, Ram, 0, R),
    reg("Lock", 47, 1, Ram, 0, RW),
    reg("Punch", 48, 2, Ram, 32, RW),
];

/// The register starting at `address`.
pub fn register_at(address: u8) -> Option<&'static Register> {
    AX12_CONTROL_TABLE.iter().find(|r| r.address == address)
}

/// The register containing byte `address` (start or high byte).
pub fn register_containing(address: u8) -> Option<&'static Register> {
    AX12_CONTROL_TABLE
        .iter()
        .find(|r| address >= r.address && address < r.address + r.size)
}

/// The register named `name` (case-insensitive).
pub fn register_named(name: &str) -> Option<&'static Register> {
    AX12_CONTROL_TABLE
        .iter()
        .find(|r| r.name.eq_ignore_ascii_case(name))
}

/// The control table image after a factory reset (unlisted addresses are 0).
pub fn default_image() -> [u8; CONTROL_TABLE_SIZE] {
    let mut img = [0u8; CONTROL_TABLE_SIZE];
    for r in AX12_CONTROL_TABLE {
        let [lo, hi] = r.default.to_le_bytes();
        if let Some(b) = img.get_mut(r.address as usize) {
            *b = lo;
        }
        if r.size == 2 {
            if let Some(b) = img.get_mut(r.address as usize + 1) {
                *b = hi;
            }
        }
    }
    img
}
