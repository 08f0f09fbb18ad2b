//! A node behind a Unix stream socket (QEMU's `-chardev socket` for a board's bus UART).

use std::io::{self, Read, Write};
use std::os::unix::io::{AsRawFd, RawFd};
use std::os::unix::net::{UnixListener, UnixStream};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use crate::node::{BusNode, NodeError, RxChar};
use crate::nodes::burst::BurstQueue;

/// Errors while setting up a Unix socket node.
#[derive(Debug, thiserror::Error)]
pub enum SocketSetupError {
    /// Could not remove a stale socket file or bind the listener.
    #[error("cannot listen on unix socket {path}: {source}")]
    Bind {
        /// The socket path.
        path: PathBuf,
        /// The cause.
        #[source]
        source: io::Error,
    },
    /// Nobody connected in time.
    #[error("no client connected to unix socket {path} within {timeout:?} (is QEMU running with -chardev socket,path={path}?)")]
    AcceptTimeout {
        /// The socket path.
        path: PathBuf,
        /// The timeout that elapsed.
        timeout: Duration,
    },
    /// `accept` or socket configuration failed.
    #[error("accepting on unix socket {path} failed: {source}")]
    Accept {
        /// The socket path.
        path: PathBuf,
        /// The cause.
        #[source]
        source: io::Error,
    },
}

/// Binds a listening Unix socket at `path`, replacing a stale socket file. The rig listens; QEMU
/// connects as a client (`-chardev socket,id=bus,path=PATH` without `server=on`).
pub fn listen(path: &Path) -> Result<UnixListener, SocketSetupError> {
    let bind_err = |source| SocketSetupError::Bind {
        path: path.to_path_buf(),
        source,
    };
    match std::fs::remove_file(path) {
        Ok(()) => {}
        Err(e) if e.kind() == io::ErrorKind::NotFound => {}
        Err(e) => return Err(bind_err(e)),
    }
    UnixListener::bind(path).map_err(bind_err)
}

/// Waits up to `timeout` for one client on `listener` (polling every millisecond).
pub fn accept_within(
    listener: &UnixListener,
    path: &Path,
    timeout: Duration,
) -> Result<UnixStream, SocketSetupError> {
    let accept_err = |source| SocketSetupError::Accept {
        path: path.to_path_buf(),
        source,
    };
    listener.set_nonblocking(true).map_err(accept_err)?;
    let deadline = Instant::now() + timeout;
    loop {
        match listener.accept() {
            Ok((stream, _)) => return Ok(stream),
            Err(e) if e.kind() == io::ErrorKind::WouldBlock => {
                if Instant::now() >= deadline {
                    return Err(SocketSetupError::AcceptTimeout {
                        path: path.to_path_buf(),
                        timeout,
                    });
                }
                std::thread::sleep(Duration::from_millis(1));
            }
            Err(e) if e.kind() == io::ErrorKind::Interrupted => {}
            Err(e) => return Err(accept_err(e)),
        }
    }
}

/// A bus node whose bytes come from and go to a connected [`UnixStream`] (non-blocking).
///
/// Bytes the peer writes are driven on the bus when the hub reads them; received characters are
/// written to the peer at their wire end time. If the peer is slow to read, outgoing bytes are
/// queued and flushed on later steps. EOF or a broken pipe is reported as
/// [`NodeError::Disconnected`].
pub struct UnixSocketNode {
    name: String,
    stream: UnixStream,
    out: BurstQueue,
    buf: Box<[u8; 4096]>,
}

impl UnixSocketNode {
    /// Wraps a connected stream (it is switched to non-blocking mode).
    pub fn new(name: impl Into<String>, stream: UnixStream) -> Result<Self, NodeError> {
        let name = name.into();
        stream
            .set_nonblocking(true)
            .map_err(|source| NodeError::Io {
                node: name.clone(),
                action: "setting the socket non-blocking",
                source,
            })?;
        Ok(Self {
            name,
            stream,
            out: BurstQueue::default(),
            buf: Box::new([0; 4096]),
        })
    }

    fn classify(&self, action: &'static str, e: io::Error) -> NodeError {
        match e.kind() {
            io::ErrorKind::BrokenPipe
            | io::ErrorKind::ConnectionReset
            | io::ErrorKind::ConnectionAborted
            | io::ErrorKind::NotConnected
            | io::ErrorKind::UnexpectedEof => NodeError::Disconnected {
                node: self.name.clone(),
                reason: format!("{action}: {e}"),
            },
            _ => NodeError::Io {
                node: self.name.clone(),
                action,
                source: e,
            },
        }
    }

    fn flush_out(&mut self) -> Result<(), NodeError> {
        while !self.out.out.is_empty() {
            let (a, _) = self.out.out.as_slices();
            match self.stream.write(a) {
                Ok(0) => {
                    return Err(NodeError::Disconnected {
                        node: self.name.clone(),
                        reason: "writing: peer accepts no more bytes".into(),
                    })
                }
                Ok(n) => {
                    self.out.out.drain(..n);
                }
                Err(e) if e.kind() == io::ErrorKind::WouldBlock => return Ok(()),
                Err(e) if e.kind() == io::ErrorKind::Interrupted => {}
                Err(e) => return Err(self.classify("writing", e)),
            }
        }
        Ok(())
    }
}

impl BusNode for UnixSocketNode {
    fn name(&self) -> &str {
        &self.name
    }

    fn poll_tx(&mut self, _now_ns: u64, out: &mut Vec<u8>) -> Result<(), NodeError> {
        if !self.out.holding() {
            self.flush_out()?;
        }
        loop {
            match self.stream.read(&mut self.buf[..]) {
                Ok(0) => {
                    return Err(NodeError::Disconnected {
                        node: self.name.clone(),
                        reason: "reading: end of stream (peer closed the socket)".into(),
                    })
                }
                Ok(n) => out.extend_from_slice(&self.buf[..n]),
                Err(e) if e.kind() == io::ErrorKind::WouldBlock => return Ok(()),
                Err(e) if e.kind() == io::ErrorKind::Interrupted => {}
                Err(e) => return Err(self.classify("reading", e)),
            }
        }
    }

    /// Passes bytes on a burst at a time: QEMU then raises one RX interrupt per frame rather
    /// than one per byte, and each guest wake-up costs host time that guest time does not see.
    fn deliver(&mut self, rx: RxChar, _now_ns: u64) -> Result<(), NodeError> {
        if self.out.push(rx) {
            self.flush_out()?;
        }
        Ok(())
    }

    fn raw_fd(&self) -> Option<RawFd> {
        Some(self.stream.as_raw_fd())
    }
}
