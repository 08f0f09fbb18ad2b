//! # rig-bench: the rig's side of real boards on the bench
//!
//! On the bench the rig talks to real boards through serial adapters (a USB-RS485 adapter on the
//! robot's bus, a USB half-duplex TTL adapter on an MF board's AX-12 bus) instead of QEMU's
//! sockets, and runs on host time: a real board's clock cannot be stopped.
//!
//! - [`serial`]: opening a port the way bench adapters need it (8N1, the baud rate, RTS as the
//!   RS485 driver enable when the adapter wants it, the low-latency setting of USB adapters),
//!   with errors that name the port and the fix;
//! - [`ax12_server`]: the rig's AX-12 models (`emulators::Ax12Bus`) served on a port, so a
//!   real MF board drives emulated servos (`rig ax12 --port PATH --ids 7,8`);
//! - [`serial_node`]: a bus-hub node on a port (a real board behind a USB-RS485 adapter);
//! - [`record`]: a bus trace captured from a port, in the QEMU runs' format (`rig record`);
//! - [`bench_file`] and [`connect`]: a spec's boards placed on the bench (`rig run SPEC
//!   --bench BENCH.toml`), or rehearsed in QEMU behind pseudo-terminals;
//! - [`rtt_log`]: a flashed board's defmt log over RTT, read through its probe during the run.
pub mod ax12_server;
pub mod bench_file;
pub mod connect;
pub mod echo;
pub mod error;
pub mod record;
pub mod rtt_log;
pub mod serial;
pub mod serial_node;

pub use error::BenchError;
