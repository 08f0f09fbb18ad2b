//! A QEMU board as a [`Board`] of the lockstep: its vCPU runs under the rig's plugin only as far
//! as it is granted, so guest time (instructions × 8 ns) is the one virtual clock; its UART
//! bytes come stamped with their instruction times and what is due to it is injected while it
//! is parked.
use std::sync::Arc;
use std::time::Duration;

use lockstep::TxEntry;
use rig_qemu::{BoardConfig, Firmware, LockstepIo, LogLine, QemuBoard, QemuError, Straps, Timing};
use run_format::report::{ClockFigures, Fate};

use super::board::{note_delivery, Board, Lines};
use super::qemu_line::lock;

/// How long QEMU may take to load the plugin and reach its first barrier (wall time).
pub const FIRST_BARRIER: Duration = Duration::from_secs(15);

/// Sockets are drained of what QEMU echoes every this many turns.
const DRAIN_EVERY: u64 = 128;

/// One QEMU board in the lockstep.
pub struct LockstepQemu {
    name: String,
    address: u8,
    qemu: QemuBoard,
    io: LockstepIo,
    lines: Lines,
    /// UARTs whose injected bytes the guest must take before it runs on (the next grant's).
    sync_mask: u32,
    /// Turns so far.
    turn: u64,
    /// Reused for the plugin's stamped bytes.
    tx: Vec<TxEntry>,
    /// It idles in `wfi`, its plugin following the sleeps.
    sleeps: bool,
    /// Bytes were handed to it at this turn: asleep or not, it may run at once.
    delivered: bool,
    /// Injections QEMU had not read within the settle timeout.
    unread: u64,
}

/// Why a board did not come up.
#[derive(Debug)]
pub enum BootError {
    /// QEMU could not start.
    Qemu(QemuError),
    /// QEMU did not reach its first barrier; what it printed.
    NoBarrier(String),
}

impl LockstepQemu {
    /// Boots `fw` at `straps` and waits for it to park at guest time 0. `sleep_after`: how
    /// long a waiting board spins before it sleeps (see `lockstep::spin`); `wfi`: let it idle
    /// in `wfi` if its plugin can follow the sleeps.
    pub fn boot(
        name: &str,
        straps: Straps,
        fw: Arc<Firmware>,
        sleep_after: Option<Duration>,
        wfi: bool,
    ) -> Result<LockstepQemu, BootError> {
        let config = BoardConfig {
            straps,
            timing: Timing::Lockstep,
            ..BoardConfig::new(name)
        };
        let mut qemu = QemuBoard::spawn(fw, &config).map_err(BootError::Qemu)?;
        let io = LockstepIo::take(&mut qemu).expect("a Lockstep board has its barrier and UARTs");
        io.port.set_sleep_after(sleep_after);
        let parked = io
            .port
            .wait_parked(|elapsed| elapsed < FIRST_BARRIER && qemu.try_exit().is_none());
        if parked.is_err() {
            let mut log = Vec::new();
            qemu.stop();
            while let Ok(l) = qemu.logs().recv_timeout(Duration::from_millis(100)) {
                log.push(l.message);
            }
            return Err(BootError::NoBarrier(log.join(" | ")));
        }
        Ok(LockstepQemu {
            name: name.to_string(),
            address: straps.address_switches,
            qemu,
            lines: Default::default(),
            sync_mask: 0,
            turn: 0,
            tx: Vec::new(),
            sleeps: wfi && io.port.sleep_capable(),
            delivered: false,
            unread: 0,
            io,
        })
    }
}

impl Board for LockstepQemu {
    fn name(&self) -> &str {
        &self.name
    }

    fn address(&self) -> u8 {
        self.address
    }

    fn lines(&self) -> &Lines {
        &self.lines
    }

    fn collect_tx(&mut self) {
        self.tx.clear();
        self.io.drain_tx(&mut self.tx);
        for e in &self.tx {
            lock(&self.lines[e.uart as usize % 3])
                .tx
                .push_back((e.t_ns, e.byte as u8));
        }
    }

    fn deliver(&mut self, fig: &mut ClockFigures) {
        let now = self.io.port.now_ns();
        // Through the region when the plugin can hand bytes to the UART itself (a plugin
        // that parks boards asleep always can), else through the sockets.
        self.io.begin(self.io.port.sleep_capable());
        let mut failed = None;
        self.delivered = false;
        for uart in 0..3 {
            let rx = std::mem::take(&mut lock(&self.lines[uart]).rx);
            if rx.is_empty() {
                continue;
            }
            self.delivered = true;
            let bytes: Vec<u8> = rx.iter().map(|&(byte, _)| byte).collect();
            note_delivery(fig, now, &rx);
            if let Err(e) = self.io.inject(uart, &bytes) {
                failed = Some(e.to_string());
            }
        }
        if let Err(e) = self.io.flush() {
            failed = Some(e.to_string());
        }
        match self.io.settle() {
            Ok(mask) => self.sync_mask = mask,
            Err(e) => {
                if matches!(e, rig_qemu::InjectError::NotTaken { .. }) {
                    self.unread += 1;
                    tracing::warn!(board = %self.name, "{e}: the bytes reach the UART late");
                }
                failed = failed.or(Some(e.to_string()));
            }
        }
        if self.turn.is_multiple_of(DRAIN_EVERY) {
            if let Err(e) = self.io.drain_sockets() {
                failed = failed.or(Some(e.to_string()));
            }
        }
        self.turn += 1;
        if let Some(why) = failed {
            // The socket failed: QEMU is going. The barrier wait that follows tells why.
            tracing::debug!(board = %self.name, "UART I/O failed: {why}");
        }
    }

    fn next_event_ns(&self) -> Option<u64> {
        // Asleep, it cannot send before its own timer wakes it, unless a byte does: a later
        // delivery is a world event (`asleep` leaves out one handed to it now).
        self.asleep().map(|(_, wake)| wake)
    }

    fn sleeps(&self) -> bool {
        self.sleeps
    }

    fn asleep(&self) -> Option<(u64, u64)> {
        // Bytes handed to it at this turn, or waiting for FIFO room, may wake it at once.
        if self.delivered || self.io.has_backlog() {
            return None;
        }
        let wake = self.io.port.asleep_until()?;
        Some((self.io.port.now_ns(), wake))
    }

    fn cpu_ns(&self) -> Option<u64> {
        process_cpu_ns(self.qemu.pid())
    }

    fn grant(&mut self, t_ns: u64) {
        self.io
            .port
            .grant(t_ns, std::mem::take(&mut self.sync_mask));
    }

    fn wait(&mut self, stuck_after: Duration) -> Result<(), Fate> {
        let LockstepQemu { qemu, io, .. } = self;
        let mut exit = None;
        let waited = io.port.wait_parked(|elapsed| {
            exit = qemu.try_exit();
            exit.is_none() && elapsed < stuck_after
        });
        let Err(waited) = waited else {
            return Ok(());
        };
        let at_ns = io.port.now_ns();
        Err(match exit {
            Some(status) => Fate::Died {
                at_ns,
                status: format!("{status:?}"),
            },
            None => {
                qemu.stop();
                Fate::Stuck {
                    at_ns,
                    waited_ns: waited.as_nanos() as u64,
                }
            }
        })
    }

    fn count(&mut self, fig: &mut ClockFigures) {
        fig.rx_overruns += self.io.overruns().iter().sum::<u64>();
        let c = self.io.port.counters();
        fig.tx_dropped += c.tx_dropped;
        fig.wfi += c.wfi;
        fig.yields += c.yields;
        fig.sleeps += c.sleeps;
        fig.naps += c.naps;
        fig.slept_ns += c.slept_ns;
        fig.clock_slips += c.clock_slips;
        fig.unread_injections += self.unread;

        let _ = self.io.drain_sockets();
    }

    fn finish(mut self: Box<Self>) -> Option<Vec<LogLine>> {
        Some(super::results::stop_qemu(&mut self.qemu, Vec::new()))
    }
}

/// CPU time (user + system) process `pid` has used so far, ns, from `/proc/<pid>/stat`.
pub fn process_cpu_ns(pid: u32) -> Option<u64> {
    let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).ok()?;
    // Fields after the command (which may hold spaces) in parentheses: utime is the 14th
    // field of the line, stime the 15th; clock ticks of 1/100 s (USER_HZ on Linux).
    let rest = &stat[stat.rfind(')')? + 2..];
    let mut fields = rest.split(' ').skip(11);
    let utime: u64 = fields.next()?.parse().ok()?;
    let stime: u64 = fields.next()?.parse().ok()?;
    Some((utime + stime) * 10_000_000)
}
