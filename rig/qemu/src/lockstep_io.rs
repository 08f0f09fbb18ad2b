//! A QEMU board's UARTs and barrier under [`Timing::Lockstep`](crate::Timing::Lockstep): what
//! the rig's coordinator drives while the vCPU is parked.
use std::io::{self, Read, Write};
use std::os::unix::io::AsRawFd;
use std::os::unix::net::UnixStream;
use std::time::{Duration, Instant};

use lockstep::{RigPort, TxEntry};

use crate::board::{QemuBoard, Uart};

/// Why the rig could not hand bytes to a parked board.
#[derive(Debug, thiserror::Error)]
pub enum InjectError {
    /// The socket failed (QEMU gone).
    #[error("UART{uart} socket: {source}")]
    Io {
        /// Which UART.
        uart: usize,
        /// The error.
        #[source]
        source: io::Error,
    },
    /// QEMU did not take the bytes: the guest has not emptied the UART's receive FIFO (on a
    /// real UART the byte would be an overrun).
    #[error("UART{uart}: QEMU did not take {pending} byte(s) within {waited:?}: the guest is not reading that UART (receive overrun)")]
    NotTaken {
        /// Which UART.
        uart: usize,
        /// Bytes (kernel accounting) still in the socket.
        pending: i32,
        /// How long the rig waited.
        waited: Duration,
    },
}

/// How long the rig waits for QEMU's main loop to read injected bytes before declaring an
/// overrun. QEMU takes them within tens of µs when the guest reads its FIFO.
const TAKE_TIMEOUT: Duration = Duration::from_millis(200);

/// A board's barrier port and the rig's ends of its three UART sockets.
pub struct LockstepIo {
    /// The barrier.
    pub port: RigPort,
    uarts: [UnixStream; 3],
    pending: u32,
    /// Bytes QEMU's chardevs sent (each also stamped in the barrier's ring), per UART.
    socket_tx: [u64; 3],
    /// Bytes lost because the UART's receive FIFO was full (the guest does not read it).
    overruns: [u64; 3],
    /// Bytes due that the FIFO had no room for yet (more than one at once: coarse steps).
    backlog: [std::collections::VecDeque<u8>; 3],
    scratch: Vec<u8>,
    /// The board is parked asleep: bytes go through the region with the grant (the plugin
    /// writes them to the UART), not through the sockets.
    direct: bool,
}

fn siocoutq(stream: &UnixStream) -> io::Result<i32> {
    let mut n: libc::c_int = 0;
    // SAFETY: TIOCOUTQ/SIOCOUTQ writes one int.
    let r = unsafe { libc::ioctl(stream.as_raw_fd(), libc::TIOCOUTQ, &mut n) };
    if r < 0 {
        Err(io::Error::last_os_error())
    } else {
        Ok(n)
    }
}

impl LockstepIo {
    /// Takes the barrier and the three UARTs of a board spawned with Lockstep timing; `None`
    /// if it was not, or they were taken already.
    pub fn take(board: &mut QemuBoard) -> Option<LockstepIo> {
        let port = board.take_lockstep()?;
        let mut take = |u| {
            let s = board.take_uart(u)?;
            s.set_nonblocking(true).ok()?;
            Some(s)
        };
        let uarts = [take(Uart::Bus)?, take(Uart::Aux)?, take(Uart::Link)?];
        Some(LockstepIo {
            port,
            uarts,
            pending: 0,
            socket_tx: [0; 3],
            overruns: [0; 3],
            backlog: Default::default(),
            scratch: vec![0; 4096],
            direct: false,
        })
        .inspect(|io| io.port.watch_uarts(0b111))
    }

    /// Writes `bytes` to UART `uart`'s receive side (call while the vCPU is parked; then
    /// [`settle`](Self::settle) before the next grant). If the UART's receive FIFO is full at
    /// the parked instruction (the guest does not read it), the bytes are lost, as in a
    /// receive overrun on the chip, and counted ([`overruns`](Self::overruns)).
    pub fn inject(&mut self, uart: usize, bytes: &[u8]) -> Result<(), InjectError> {
        const FR_RXFF: u32 = 1 << 6;
        const FR_RXFE: u32 = 1 << 4;
        let fr = self.port.uart_flags(uart);
        // A full FIFO takes nothing; a non-empty one at least one more byte (QEMU reads one
        // at a time while there is room); an empty one its whole depth (16).
        let room = if fr & FR_RXFF != 0 {
            0
        } else if fr & FR_RXFE != 0 {
            16
        } else {
            1
        };
        if room == 0 {
            self.overruns[uart] += bytes.len() as u64;
            return Ok(());
        }
        self.backlog[uart].extend(bytes);
        self.flush_backlog(uart, room)
    }

    /// Starts a turn of deliveries: the board parked asleep (`direct`: bytes go with the
    /// grant, through the region) or running (through the sockets).
    pub fn begin(&mut self, direct: bool) {
        self.port.clear_staged();
        self.direct = direct;
    }

    /// Writes what the FIFO has room for of UART `uart`'s backlog.
    fn flush_backlog(&mut self, uart: usize, room: usize) -> Result<(), InjectError> {
        let take = self.backlog[uart].len().min(room);
        if take == 0 {
            return Ok(());
        }
        let chunk: Vec<u8> = self.backlog[uart].iter().take(take).copied().collect();
        if self.direct {
            let left = self.port.stage_rx(uart, &chunk).len();
            self.backlog[uart].drain(..chunk.len() - left);
            return Ok(());
        }
        match self.uarts[uart].write(&chunk) {
            Ok(n) => {
                self.backlog[uart].drain(..n);
            }
            Err(e) if e.kind() == io::ErrorKind::WouldBlock => {}
            Err(source) => return Err(InjectError::Io { uart, source }),
        }
        self.pending |= 1 << uart;
        Ok(())
    }

    /// Passes on backlogged bytes the FIFO now has room for (call at every barrier).
    pub fn flush(&mut self) -> Result<(), InjectError> {
        for uart in 0..3 {
            if !self.backlog[uart].is_empty() {
                let room = usize::from(self.port.uart_flags(uart) & (1 << 6) == 0);
                self.flush_backlog(uart, room)?;
            }
        }
        Ok(())
    }

    /// Whether bytes wait for room in a receive FIFO (they go in at a later turn).
    pub fn has_backlog(&self) -> bool {
        self.backlog.iter().any(|b| !b.is_empty())
    }

    /// Bytes lost per UART because its receive FIFO was full.
    pub fn overruns(&self) -> [u64; 3] {
        self.overruns
    }

    /// Waits until QEMU has read every injected byte; returns the sync mask for the next
    /// grant (the UARTs the plugin must synchronise with) and clears it.
    pub fn settle(&mut self) -> Result<u32, InjectError> {
        let mask = std::mem::take(&mut self.pending);
        for uart in 0..3 {
            if mask & (1 << uart) == 0 {
                continue;
            }
            let start = Instant::now();
            let mut spins = 0u32;
            loop {
                let n = siocoutq(&self.uarts[uart])
                    .map_err(|source| InjectError::Io { uart, source })?;
                if n == 0 {
                    break;
                }
                let waited = start.elapsed();
                if waited > TAKE_TIMEOUT {
                    return Err(InjectError::NotTaken {
                        uart,
                        pending: n,
                        waited,
                    });
                }
                spins += 1;
                if spins > 100 {
                    // SAFETY: no preconditions.
                    unsafe { libc::sched_yield() };
                }
            }
        }
        Ok(mask)
    }

    /// Reads and counts what QEMU's chardevs sent (the same bytes as the barrier's ring, which
    /// the rig uses for their times), so QEMU never blocks on a full socket.
    pub fn drain_sockets(&mut self) -> Result<(), InjectError> {
        for uart in 0..3 {
            loop {
                match self.uarts[uart].read(&mut self.scratch) {
                    Ok(0) => {
                        return Err(InjectError::Io {
                            uart,
                            source: io::ErrorKind::UnexpectedEof.into(),
                        })
                    }
                    Ok(n) => self.socket_tx[uart] += n as u64,
                    Err(e) if e.kind() == io::ErrorKind::WouldBlock => break,
                    Err(e) if e.kind() == io::ErrorKind::Interrupted => {}
                    Err(source) => return Err(InjectError::Io { uart, source }),
                }
            }
        }
        Ok(())
    }

    /// Bytes QEMU's chardevs sent, per UART (a cross-check of the stamped ring).
    pub fn socket_tx(&self) -> [u64; 3] {
        self.socket_tx
    }

    /// Moves the stamped transmitted bytes into `out`.
    pub fn drain_tx(&mut self, out: &mut Vec<TxEntry>) {
        self.port.drain_tx(out);
    }
}
