//! A bus node on a serial port: a real board behind a USB-RS485 adapter, in a hub on host time
//! (`bus_hub::Hub::new`, the monotonic clock), as a QEMU board is behind a Unix socket.
//!
//! Bytes the board drives are read from the port and driven on the bus when the hub reads
//! them; what the other nodes drive is written to the port a burst at a time. An RS485 adapter
//! hears its own transmission: with `echo` that copy is dropped ([`EchoFilter`]). A port that
//! fails (unplugged) is reported as [`NodeError::Disconnected`], so the hub carries on without
//! it and the trace so far is kept.
//!
//! An adapter hands the rig a frame in pieces (USB packets, its latency timer; a pty, QEMU's
//! writes), though the board sent it back to back. With [`SerialNode::with_reassembly`] the
//! node holds what it read until the port has been quiet that long, and drives it as one
//! burst, so the trace shows the frame whole; its start is then stamped when it is released,
//! late by the adapter's delay plus the gap, which a run on the bench reports. On the RS485 bus
//! ([`SerialNode::with_bus_frames`]) a piece that completes a frame of the bus protocol (its
//! header gives its length) is released at once, so the gap is only the fallback for bytes
//! that never complete one.
use std::io::{ErrorKind, Read, Write};
use std::os::fd::{AsRawFd, RawFd};
use std::time::Duration;

use bus_hub::{BurstQueue, BusNode, Clock, MonotonicClock, NodeError, RxChar};
use serialport::{SerialPort, TTYPort};

use crate::echo::EchoFilter;

/// A hub node on an open serial port.
pub struct SerialNode {
    name: String,
    port: TTYPort,
    echo: EchoFilter,
    out: BurstQueue,
    buf: Box<[u8; 1024]>,
    /// Bytes read and held back, and when the last of them was read (run time, ns).
    held: Vec<u8>,
    last_read_ns: u64,
    reassembly_ns: u64,
    clock: Option<MonotonicClock>,
    /// With framing: what the held bytes go through, and how many of them end in a complete
    /// frame (or a decode error) and may go on the wire now.
    frames: Option<(Box<dyn Framer>, usize)>,
}

/// What tells where a frame of the line's protocol ends: one byte at a time, `true` when the
/// byte completes a frame (or what turned out to be garbage).
pub trait Framer: Send {
    /// Feeds one byte.
    fn push(&mut self, byte: u8) -> bool;
    /// What is buffered was released without completing: forget it.
    fn reset(&mut self);
}

/// The robot's bus: the bus protocol's decoder (its header gives a frame's length).
#[derive(Default)]
pub struct BusFrames(bus_protocol::Decoder);

impl Framer for BusFrames {
    fn push(&mut self, byte: u8) -> bool {
        let mut done = false;
        let mut event = self.0.push(byte).is_some();
        while event {
            done = true;
            event = self.0.poll().is_some();
        }
        done
    }
    fn reset(&mut self) {
        while self.0.idle().is_some() {}
    }
}

/// An AX-12 bus: the Dynamixel 1.0 packet decoder.
#[derive(Default)]
pub struct DynamixelFrames(dynamixel::PacketDecoder);

impl Framer for DynamixelFrames {
    fn push(&mut self, byte: u8) -> bool {
        let mut done = self.0.push(byte).is_some();
        while self.0.poll().is_some() {
            done = true;
        }
        done
    }
    fn reset(&mut self) {
        self.0.reset();
    }
}

impl SerialNode {
    /// The node `name` on `port` (from [`crate::serial::open`]); `echo`: the adapter hears its
    /// own transmission.
    pub fn new(name: impl Into<String>, mut port: TTYPort, echo: bool) -> Result<Self, NodeError> {
        let name = name.into();
        // Reads never wait: the hub waits in epoll on the port's descriptor.
        port.set_timeout(Duration::ZERO)
            .map_err(|e| NodeError::Io {
                node: name.clone(),
                action: "setting the port's timeout",
                source: e.into(),
            })?;
        Ok(SerialNode {
            name,
            port,
            echo: EchoFilter::new(echo),
            out: BurstQueue::default(),
            buf: Box::new([0; 1024]),
            held: Vec::new(),
            last_read_ns: 0,
            reassembly_ns: 0,
            clock: None,
            frames: None,
        })
    }

    /// Held bytes that complete a frame of the line's protocol (or a decode error) are
    /// released at once; the reassembly gap only bounds the rest.
    pub fn with_frames(mut self, framer: impl Framer + 'static) -> Self {
        self.frames = Some((Box::new(framer), 0));
        self
    }

    /// [`with_frames`](Self::with_frames) of the robot's bus.
    pub fn with_bus_frames(self) -> Self {
        self.with_frames(BusFrames::default())
    }

    /// Holds what the port hands over until it has been quiet for `gap_ns`, then drives it
    /// as one burst (see the module documentation). 0, the default, drives bytes as read.
    pub fn with_reassembly(mut self, gap_ns: u64) -> Self {
        self.reassembly_ns = gap_ns;
        self
    }

    /// Echoed bytes dropped so far.
    pub fn echo_dropped(&self) -> u64 {
        self.echo.dropped
    }

    fn gone(&self, action: &str, e: std::io::Error) -> NodeError {
        NodeError::Disconnected {
            node: self.name.clone(),
            reason: format!("{action} the serial port: {e}"),
        }
    }

    /// Reads everything the port has into `held` (echo dropped), without waiting.
    fn read_port(&mut self) -> Result<(), NodeError> {
        loop {
            match self.port.read(&mut self.buf[..]) {
                // Readable but nothing to read: the other end hung up.
                Ok(0) => {
                    return Err(self.gone(
                        "reading",
                        std::io::Error::new(ErrorKind::UnexpectedEof, "hung up"),
                    ))
                }
                Ok(n) => {
                    let fresh = self.echo.filter(&self.buf[..n]);
                    self.held.extend_from_slice(&fresh);
                }
                Err(e) if matches!(e.kind(), ErrorKind::TimedOut | ErrorKind::WouldBlock) => {
                    return Ok(())
                }
                Err(e) if e.kind() == ErrorKind::Interrupted => {}
                Err(e) => return Err(self.gone("reading", e)),
            }
        }
    }

    fn flush_out(&mut self) -> Result<(), NodeError> {
        if self.out.out.is_empty() {
            return Ok(());
        }
        // One write per burst: a burst handed over in two writes can reach the board in two
        // pieces, with a silence between them that its idle-line check takes for a frame's end.
        // The write waits (the port's own timeout) for room: a burst is a few hundred bytes.
        let burst = self.out.out.make_contiguous();
        let written = self.port.write_all(burst).and_then(|()| self.port.flush());
        self.echo.sent(burst);
        self.out.out.clear();
        written.map_err(|e| self.gone("writing to", e))
    }
}

impl BusNode for SerialNode {
    fn name(&self) -> &str {
        &self.name
    }

    fn poll_tx(&mut self, now_ns: u64, out: &mut Vec<u8>) -> Result<(), NodeError> {
        if !self.out.holding() {
            self.flush_out()?;
        }
        let before = self.held.len();
        let read = self.read_port();
        if self.held.len() > before {
            self.last_read_ns = self.clock.map_or(now_ns, |c| c.now_ns().max(now_ns));
            if let Some((framer, ready)) = self.frames.as_mut() {
                for (i, &b) in self.held.iter().enumerate().skip(before) {
                    if framer.push(b) {
                        *ready = i + 1;
                    }
                }
            }
        }
        // Bytes read before an error still go on the wire; read bytes wait for their time.
        let due = now_ns >= self.last_read_ns;
        let quiet = now_ns >= self.last_read_ns.saturating_add(self.reassembly_ns);
        if read.is_err() || (due && quiet) {
            out.append(&mut self.held);
            if let Some((framer, ready)) = self.frames.as_mut() {
                // Whatever the framer still holds was released without completing.
                framer.reset();
                *ready = 0;
            }
        } else if let Some((_, ready)) = self.frames.as_mut().filter(|(_, r)| due && *r > 0) {
            out.extend(self.held.drain(..*ready));
            *ready = 0;
        }
        read
    }

    fn deliver(&mut self, rx: RxChar, _now_ns: u64) -> Result<(), NodeError> {
        if self.out.push(rx) {
            self.flush_out()?;
        }
        Ok(())
    }

    fn next_wakeup_ns(&self) -> Option<u64> {
        if self.held.is_empty() {
            return None;
        }
        let framed = self.frames.as_ref().is_some_and(|(_, ready)| *ready > 0);
        Some(if framed {
            self.last_read_ns
        } else {
            self.last_read_ns.saturating_add(self.reassembly_ns)
        })
    }

    fn raw_fd(&self) -> Option<RawFd> {
        Some(self.port.as_raw_fd())
    }

    /// Stamps what it reads with the run's clock when it read it, even when the hub steps
    /// through earlier deadlines first (a runner catching up after a late turn): the bytes go
    /// on the wire at that time, not before.
    fn start_clock(&mut self, clock: MonotonicClock) {
        self.clock = Some(clock);
    }
}
