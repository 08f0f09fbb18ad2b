//! Opening a serial port the way bench adapters need it.
//!
//! - 8N1 at the asked baud rate, no flow control, exclusive: serialport locks the port
//!   (`flock`), so a second program (root included) is refused with [`BenchError::Busy`].
//! - **RTS as the RS485 driver enable** (`rts_driver_enable`): for adapters whose transceiver's
//!   DE pin is wired to RTS, the kernel's RS485 mode (`TIOCSRS485`) raises RTS while sending and
//!   drops it after the last stop bit. Most USB-RS485 adapters switch by themselves and need
//!   nothing.
//! - **Low latency** (`low_latency`, on by default): USB serial drivers (FTDI's above all) hold
//!   received bytes up to 16 ms before passing them on; `ASYNC_LOW_LATENCY` makes them pass
//!   each one at once, which a 1 ms answer window needs. Ports without the setting (a pty, a
//!   UART without it) are used as they are and say so in [`Opened::low_latency`].
use std::os::fd::AsRawFd;
use std::path::{Path, PathBuf};
use std::time::Duration;

use serialport::{DataBits, FlowControl, Parity, StopBits, TTYPort};

use crate::BenchError;

/// How to open a port.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SerialSettings {
    /// The device (`/dev/ttyUSB0`, `/dev/serial/by-id/...`).
    pub path: PathBuf,
    /// Baud rate (8N1).
    pub baud: u32,
    /// Drive RTS as the RS485 driver enable (kernel RS485 mode).
    pub rts_driver_enable: bool,
    /// Ask the driver to pass received bytes on at once.
    pub low_latency: bool,
}

impl SerialSettings {
    /// `path` at `baud`, low latency on, no RTS driver enable.
    pub fn new(path: impl Into<PathBuf>, baud: u32) -> Self {
        SerialSettings {
            path: path.into(),
            baud,
            rts_driver_enable: false,
            low_latency: true,
        }
    }
}

/// What became of the low-latency setting.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum LowLatency {
    /// Not asked for.
    NotAsked,
    /// Set (or already set).
    On,
    /// The port has no such setting (a pty, or a driver without it): bytes may be held back.
    Unsupported(String),
}

/// An open port.
#[derive(Debug)]
pub struct Opened {
    /// The port; reads time out after [`READ_TIMEOUT`].
    pub port: TTYPort,
    /// Whether the driver passes bytes on at once.
    pub low_latency: LowLatency,
}

/// How long a read waits for a byte before returning nothing.
pub const READ_TIMEOUT: Duration = Duration::from_millis(1);

/// `ASYNC_LOW_LATENCY` of `<linux/serial.h>`.
const ASYNC_LOW_LATENCY: i32 = 1 << 13;
/// `SER_RS485_ENABLED | SER_RS485_RTS_ON_SEND` of `<linux/serial.h>`.
const RS485_RTS_ON_SEND: u32 = 0b11;

/// Opens the port of `s`.
pub fn open(s: &SerialSettings) -> Result<Opened, BenchError> {
    let port = serialport::new(s.path.to_string_lossy(), s.baud)
        .data_bits(DataBits::Eight)
        .parity(Parity::None)
        .stop_bits(StopBits::One)
        .flow_control(FlowControl::None)
        .timeout(READ_TIMEOUT)
        .open_native()
        .map_err(|source| open_error(&s.path, s.baud, source))?;
    if s.rts_driver_enable {
        enable_rs485(&port).map_err(|source| BenchError::NoRs485 {
            path: s.path.clone(),
            source,
        })?;
    }
    let low_latency = if s.low_latency {
        match set_low_latency(&port) {
            Ok(()) => LowLatency::On,
            Err(e) => LowLatency::Unsupported(e.to_string()),
        }
    } else {
        LowLatency::NotAsked
    };
    Ok(Opened { port, low_latency })
}

fn open_error(path: &Path, baud: u32, source: serialport::Error) -> BenchError {
    let path = path.to_path_buf();
    if !path.exists() {
        return BenchError::Missing { path, source };
    }
    // serialport locks the port (`flock`) and reports "Unable to acquire exclusive lock".
    let text = source.description.to_lowercase();
    let busy = text.contains("busy")
        || text.contains("exclusive lock")
        || matches!(
            source.kind,
            serialport::ErrorKind::Io(std::io::ErrorKind::ResourceBusy)
        );
    if busy {
        BenchError::Busy { path, source }
    } else {
        BenchError::Open { path, baud, source }
    }
}

fn set_low_latency(port: &TTYPort) -> std::io::Result<()> {
    // `struct serial_struct` is 72 bytes on 64-bit Linux; `flags` is its fifth `int`.
    let mut serial = [0i32; 32];
    let fd = port.as_raw_fd();
    // SAFETY: TIOCGSERIAL fills a `struct serial_struct`, smaller than the buffer.
    if unsafe { libc::ioctl(fd, libc::TIOCGSERIAL, serial.as_mut_ptr()) } != 0 {
        return Err(std::io::Error::last_os_error());
    }
    if serial[4] & ASYNC_LOW_LATENCY != 0 {
        return Ok(());
    }
    serial[4] |= ASYNC_LOW_LATENCY;
    // SAFETY: as above, the buffer holds what TIOCGSERIAL returned.
    if unsafe { libc::ioctl(fd, libc::TIOCSSERIAL, serial.as_ptr()) } != 0 {
        return Err(std::io::Error::last_os_error());
    }
    Ok(())
}

fn enable_rs485(port: &TTYPort) -> std::io::Result<()> {
    // `struct serial_rs485`: flags, delay before, delay after, 5 words of padding.
    let rs485: [u32; 8] = [RS485_RTS_ON_SEND, 0, 0, 0, 0, 0, 0, 0];
    // SAFETY: TIOCSRS485 reads a `struct serial_rs485` (32 bytes) from the pointer.
    if unsafe { libc::ioctl(port.as_raw_fd(), libc::TIOCSRS485, rs485.as_ptr()) } != 0 {
        return Err(std::io::Error::last_os_error());
    }
    Ok(())
}

/// A serial port of this machine, as `rig bench list` shows it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct PortInfo {
    /// The device (`/dev/ttyUSB0`).
    pub path: PathBuf,
    /// Its stable name under `/dev/serial/by-id/`, if udev made one (USB adapters).
    pub by_id: Option<PathBuf>,
    /// What it is: `USB 0403:6001 FTDI FT232R USB UART (serial A10K)`, `PCI`, `unknown`.
    pub kind: String,
}

/// The serial ports of this machine (from sysfs), with their stable names.
pub fn ports() -> Result<Vec<PortInfo>, serialport::Error> {
    let by_id: Vec<(PathBuf, PathBuf)> = std::fs::read_dir("/dev/serial/by-id")
        .map(|dir| {
            dir.filter_map(Result::ok)
                .filter_map(|e| {
                    let link = e.path();
                    std::fs::canonicalize(&link).ok().map(|dev| (dev, link))
                })
                .collect()
        })
        .unwrap_or_default();
    let mut ports: Vec<PortInfo> = serialport::available_ports()?
        .into_iter()
        .map(|p| {
            let path = PathBuf::from(&p.port_name);
            PortInfo {
                by_id: by_id
                    .iter()
                    .find(|(dev, _)| *dev == path)
                    .map(|(_, link)| link.clone()),
                kind: kind_of(&p.port_type),
                path,
            }
        })
        .collect();
    ports.sort_by(|a, b| a.path.cmp(&b.path));
    Ok(ports)
}

/// `USB 0403:6001 FTDI FT232R USB UART (serial A10K)`, `PCI`, `Bluetooth`, `unknown`.
pub fn kind_of(t: &serialport::SerialPortType) -> String {
    match t {
        serialport::SerialPortType::UsbPort(u) => {
            let mut s = format!("USB {:04x}:{:04x}", u.vid, u.pid);
            for part in [&u.manufacturer, &u.product].into_iter().flatten() {
                s.push(' ');
                s.push_str(part);
            }
            if let Some(serial) = &u.serial_number {
                s.push_str(&format!(" (serial {serial})"));
            }
            s
        }
        serialport::SerialPortType::PciPort => "PCI".into(),
        serialport::SerialPortType::BluetoothPort => "Bluetooth".into(),
        serialport::SerialPortType::Unknown => "unknown".into(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_usb_adapter_is_named_by_its_ids_and_strings() {
        let usb = serialport::SerialPortType::UsbPort(serialport::UsbPortInfo {
            vid: 0x0403,
            pid: 0x6001,
            serial_number: Some("A10K".into()),
            manufacturer: Some("FTDI".into()),
            product: Some("FT232R USB UART".into()),
            interface: None,
        });
        assert_eq!(
            kind_of(&usb),
            "USB 0403:6001 FTDI FT232R USB UART (serial A10K)"
        );
        assert_eq!(kind_of(&serialport::SerialPortType::PciPort), "PCI");
    }

    #[test]
    fn every_listed_port_exists() {
        for p in ports().expect("sysfs lists the ports") {
            assert!(p.path.exists(), "{p:?}");
        }
    }
}
