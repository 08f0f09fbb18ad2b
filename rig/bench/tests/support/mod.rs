//! Helpers shared by the bench tests.
pub mod defmt_frames;

/// A pseudo-terminal standing in for an adapter: its far end, and the path of the end the rig
/// opens as a port (closed here, as an adapter's device is until the rig opens it).
#[allow(dead_code)] // not every test file uses it
pub fn pty() -> (serialport::TTYPort, String) {
    let (far, slave) = serialport::TTYPort::pair().expect("a pseudo-terminal");
    let path = serialport::SerialPort::name(&slave).expect("a pty has a path");
    drop(slave);
    (far, path)
}
