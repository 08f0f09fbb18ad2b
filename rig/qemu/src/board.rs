//! One QEMU `lm3s6965evb` instance booting one firmware.
use std::io::{Read, Write};
use std::os::unix::net::{UnixListener, UnixStream};
use std::os::unix::process::CommandExt;
use std::path::PathBuf;
use std::process::{Child, ChildStderr, Command, ExitStatus, Stdio};
use std::sync::mpsc::{self, Receiver, Sender};
use std::sync::Arc;
use std::time::{Duration, Instant};

use io_link::{FromBoard, Straps, ToBoard};

use crate::defmt_log::{self, LineSource, LogLine};
use crate::{Firmware, RunDir};

/// How guest time relates to host time. Both use `-icount shift=3` (8 ns per instruction), so
/// a firmware's own latency measurements are instruction-based and repeat to the tick.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Timing {
    /// `align=on,sleep=on`: guest time tracks host time (QEMU sleeps when the guest is ahead
    /// and while it idles). Needed when host-side models (bus hub, plant) run in host time.
    #[default]
    Realtime,
    /// `align=off,sleep=off`: guest time runs as fast as QEMU executes and jumps over idle
    /// periods. For firmware-only runs.
    FreeRunning,
    /// No `-icount`: guest time is host time and instructions run as fast as QEMU translates
    /// them, as a real board runs on its own crystal. For boards standing in for hardware on
    /// the bench, where the rig runs on host time too (they idle with `wfi`).
    HostClock,
    /// `align=off,sleep=off` with the rig's lockstep plugin: the vCPU runs only as far as the
    /// rig grants ([`QemuBoard::take_lockstep`]), so guest time, instructions × 8 ns, is the
    /// rig's one virtual clock. Needs QEMU >= 9.2.
    Lockstep,
}

impl Timing {
    /// The `-icount` option for this mode (`none` for [`Timing::HostClock`]).
    pub fn icount(self) -> &'static str {
        match self {
            Timing::Realtime => "shift=3,align=on,sleep=on",
            Timing::FreeRunning | Timing::Lockstep => "shift=3,align=off,sleep=off",
            Timing::HostClock => "none",
        }
    }
}

/// The three UARTs of the board, in QEMU's `-serial` order.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Uart {
    /// UART0: the RS485 bus.
    Bus = 0,
    /// UART1: the AX-12 bus (MF) or the XBee (IA).
    Aux = 1,
    /// UART2: the I/O link (straps, and later PWM, encoders, ADC, GPIO).
    Link = 2,
}

/// How to start one board.
#[derive(Debug, Clone)]
pub struct BoardConfig {
    /// A short name for logs and the run directory (`mf1`, `ia`, ...).
    pub name: String,
    /// What the board's strap pins read (MF address switches, IA jumpers).
    pub straps: Straps,
    /// Guest/host time relation.
    pub timing: Timing,
    /// The QEMU binary; `None` looks up `qemu-system-arm` on `PATH`.
    pub qemu: Option<PathBuf>,
    /// UARTs (indexed by [`Uart`]) on a pseudo-terminal instead of a Unix socket: the board
    /// then looks like a real one behind a serial adapter ([`QemuBoard::pty`] names the
    /// device to open). Not with [`Timing::Lockstep`], whose UARTs are the rig's.
    pub pty: [bool; 3],
}

impl BoardConfig {
    /// A board called `name` with all straps off, real-time timing.
    pub fn new(name: impl Into<String>) -> Self {
        BoardConfig {
            name: name.into(),
            straps: Straps::default(),
            timing: Timing::default(),
            qemu: None,
            pty: [false; 3],
        }
    }
}

/// Why a board could not be started.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum QemuError {
    /// No QEMU binary.
    #[error("qemu-system-arm not found on PATH (install it: `apt-get install qemu-system-arm`, or run `scripts/setup`)")]
    QemuMissing,
    /// An I/O step failed.
    #[error("{what}: {source}")]
    Io {
        /// What the rig was doing.
        what: String,
        /// The error.
        source: std::io::Error,
    },
    /// QEMU stopped before connecting its UARTs.
    #[error("QEMU exited during start-up ({status}): {stderr}")]
    ExitedEarly {
        /// Its exit status.
        status: ExitStatus,
        /// What it printed on stderr.
        stderr: String,
    },
    /// The lockstep plugin is not built.
    #[error("the lockstep plugin {} was not found (looked in {}): build it with `cargo build -p qemu-lockstep`, or point RIG_QEMU_PLUGIN at it", crate::PLUGIN_FILE, looked.iter().map(|p| p.display().to_string()).collect::<Vec<_>>().join(", "))]
    PluginMissing {
        /// Where the rig looked.
        looked: Vec<PathBuf>,
    },
    /// QEMU is older than the plugin API the lockstep plugin needs.
    #[error("qemu-system-arm {found} is too old for the rig's lockstep plugin (it needs QEMU >= 9.2, TCG plugin API v4): on Debian 12 install it from bookworm-backports (`apt-get install -t bookworm-backports qemu-system-arm`, which `scripts/setup` does); Debian 13's own QEMU is recent enough")]
    QemuTooOld {
        /// The version found.
        found: String,
    },
    /// QEMU refused to load the plugin.
    #[error("QEMU cannot load the rig's lockstep plugin ({stderr}): it needs a QEMU built with TCG plugins, version >= 9.2 (plugin API v4); on Debian 12 install qemu-system-arm from bookworm-backports (`scripts/setup` does)")]
    PluginRefused {
        /// What QEMU said.
        stderr: String,
    },
    /// The shared-memory region for the lockstep barrier could not be created.
    #[error("lockstep shared memory: {0}")]
    Region(#[from] lockstep::RegionError),
    /// A pseudo-terminal UART was asked for under lockstep timing.
    #[error("UART{uart} cannot be a pseudo-terminal under lockstep timing (the lockstep plugin carries the UARTs)")]
    PtyUnderLockstep {
        /// Which UART.
        uart: usize,
    },
    /// QEMU did not connect its UART sockets in time.
    #[error("QEMU did not connect UART{uart} within {secs} s")]
    ConnectTimeout {
        /// Which UART.
        uart: usize,
        /// The time allowed.
        secs: u64,
    },
}

fn io(what: impl Into<String>) -> impl FnOnce(std::io::Error) -> QemuError {
    let what = what.into();
    move |source| QemuError::Io { what, source }
}

/// How a board's run ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Exit {
    /// The firmware exited through semihosting (or QEMU stopped by itself) with this code.
    Code(i32),
    /// The rig stopped QEMU.
    Stopped,
}

/// A running QEMU instance. Dropping it stops QEMU and removes its run directory.
pub struct QemuBoard {
    name: String,
    child: Child,
    uarts: [Option<UnixStream>; 3],
    /// The pseudo-terminals' device paths, and their slave ends held open: a pty whose
    /// slave side was never open refuses the master's writes.
    ptys: [Option<(PathBuf, std::os::fd::OwnedFd)>; 3],
    logs: Receiver<LogLine>,
    link_events: Receiver<FromBoard>,
    started: Instant,
    exit: Option<Exit>,
    /// The lockstep barrier (Lockstep timing): the rig's port until taken, and the region, to
    /// release the vCPU before stopping QEMU.
    lockstep: Option<lockstep::RigPort>,
    region: Option<Arc<lockstep::Region>>,
    // Declared last: removed after QEMU is gone.
    rundir: RunDir,
}

/// Start-up stderr lines of QEMU that mean nothing for a run.
const QEMU_NOISE: &[&str] = &["Timer with period zero, disabling"];

/// How long QEMU may take to connect its UART sockets.
const CONNECT_TIMEOUT: Duration = Duration::from_secs(10);

impl QemuBoard {
    /// Boots `firmware` in a new QEMU instance.
    pub fn spawn(firmware: Arc<Firmware>, config: &BoardConfig) -> Result<Self, QemuError> {
        let qemu = match &config.qemu {
            Some(path) => path.clone(),
            None => which::which("qemu-system-arm").map_err(|_| QemuError::QemuMissing)?,
        };
        if !qemu.exists() {
            return Err(QemuError::QemuMissing);
        }
        let rundir = RunDir::new(&config.name).map_err(io("creating the run directory"))?;
        let mut listeners = Vec::new();
        let mut args: Vec<String> = [
            "-cpu",
            "cortex-m3",
            "-machine",
            "lm3s6965evb",
            "-display",
            "none",
            "-monitor",
            "none",
            "-nodefaults",
            // lm3s6965evb always has its `stellaris_enet` NIC, and QEMU warns at every boot
            // that a NIC has no peer (`-nic none` or `-net none` does not stop it, QEMU 10.0):
            // give it a user-mode backend that reaches nothing (`restrict=on`; `ipv6=off`
            // arms no router-advertisement timer). The firmware never enables the controller.
            "-nic",
            "user,restrict=on,ipv6=off",
            "-semihosting-config",
            "enable=on,target=native",
        ]
        .iter()
        .map(|s| s.to_string())
        .collect();
        if config.timing != Timing::HostClock {
            args.push("-icount".into());
            args.push(config.timing.icount().to_string());
        }
        let region = if config.timing == Timing::Lockstep {
            crate::plugin::check_qemu(&qemu)?;
            let plugin = crate::plugin::find_plugin()?;
            let region = Arc::new(lockstep::Region::create(&config.name)?);
            args.push("-plugin".into());
            args.push(format!("{},shm={}", plugin.display(), region.path()));
            Some(region)
        } else {
            None
        };
        let mut ptys: [Option<Pty>; 3] = [None, None, None];
        for (uart, pty) in ptys.iter_mut().enumerate() {
            if config.pty[uart] {
                if config.timing == Timing::Lockstep {
                    return Err(QemuError::PtyUnderLockstep { uart });
                }
                // The rig makes the pseudo-terminal and hands QEMU its master end as a tty
                // (`-add-fd`, `/dev/fdset`): QEMU's own `pty` backend reads nothing until its
                // 1 s reconnect poll notices the other end was opened.
                let pair = Pty::open()
                    .map_err(io(format!("creating a pseudo-terminal for UART{uart}")))?;
                let set = uart + 1;
                args.push("-add-fd".into());
                args.push(format!("fd={},set={set}", pair.master_fd()));
                args.push("-chardev".into());
                args.push(format!("serial,id=uart{uart},path=/dev/fdset/{set}"));
                args.push("-serial".into());
                args.push(format!("chardev:uart{uart}"));
                *pty = Some(pair);
                continue;
            }
            let path = rundir.join(&format!("uart{uart}.sock"));
            let listener = UnixListener::bind(&path).map_err(io(format!("binding {path:?}")))?;
            listener
                .set_nonblocking(true)
                .map_err(io("configuring a UART socket"))?;
            listeners.push((uart, listener));
            args.push("-chardev".into());
            args.push(format!("socket,id=uart{uart},path={}", path.display()));
            args.push("-serial".into());
            args.push(format!("chardev:uart{uart}"));
        }
        args.push("-kernel".into());
        args.push(firmware.path().display().to_string());

        let mut command = Command::new(&qemu);
        command
            .args(&args)
            .current_dir(rundir.path())
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped());
        let inherit: Vec<i32> = ptys.iter().flatten().map(Pty::master_fd).collect();
        // SAFETY: prctl and fcntl are async-signal-safe system calls; QEMU then dies with the
        // rig, even on SIGKILL, and inherits (only) its pseudo-terminals' master ends.
        unsafe {
            command.pre_exec(move || {
                if libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGKILL) != 0 {
                    return Err(std::io::Error::last_os_error());
                }
                for &fd in &inherit {
                    if libc::fcntl(fd, libc::F_SETFD, 0) != 0 {
                        return Err(std::io::Error::last_os_error());
                    }
                }
                Ok(())
            });
        }
        let started = Instant::now();
        let mut child = command
            .spawn()
            .map_err(io(format!("starting {}", qemu.display())))?;
        tracing::debug!(board = %config.name, pid = child.id(), "QEMU started");

        let mut uarts: [Option<UnixStream>; 3] = [None, None, None];
        for (uart, listener) in listeners {
            match accept(&listener, &mut child, uart) {
                Ok(stream) => uarts[uart] = Some(stream),
                Err(e) => {
                    let _ = child.kill();
                    let _ = child.wait();
                    return Err(e);
                }
            }
        }
        // QEMU has its own copy of each master end now.
        let ptys = ptys.map(|p| p.map(Pty::into_slave));
        let mut board = QemuBoard {
            name: config.name.clone(),
            child,
            uarts,
            ptys,
            logs: mpsc::channel().1,
            link_events: mpsc::channel().1,
            started,
            exit: None,
            lockstep: region.as_ref().map(|r| lockstep::RigPort::new(r.clone())),
            region,
            rundir,
        };
        // Under lockstep the I/O link is the caller's, in virtual time like the other UARTs.
        if config.timing != Timing::Lockstep && !config.pty[Uart::Link as usize] {
            let link = board.uarts[Uart::Link as usize]
                .take()
                .expect("the link is connected");
            let (link_tx, link_rx) = mpsc::channel();
            board.link_events = link_rx;
            let straps = config.straps;
            // QEMU sleeps through a `wfi` in real time only when guest time tracks host time.
            let wfi = matches!(config.timing, Timing::Realtime | Timing::HostClock);
            link.set_nonblocking(false)
                .map_err(io("configuring the I/O link socket"))?;
            std::thread::Builder::new()
                .name(format!("{}-link", config.name))
                .spawn(move || serve_link(link, straps, wfi, link_tx))
                .map_err(io("starting the I/O link thread"))?;
        }

        let (tx, rx) = mpsc::channel();
        board.logs = rx;
        let stdout = board.child.stdout.take().expect("stdout is piped");
        let stderr = board.child.stderr.take().expect("stderr is piped");
        let etx = tx.clone();
        std::thread::Builder::new()
            .name(format!("{}-defmt", config.name))
            .spawn(move || defmt_log::pump(firmware, stdout, started, tx))
            .map_err(io("starting the log thread"))?;
        std::thread::Builder::new()
            .name(format!("{}-stderr", config.name))
            .spawn(move || pump_stderr(stderr, started, etx))
            .map_err(io("starting the stderr thread"))?;
        Ok(board)
    }

    /// The rig's end of the lockstep barrier (Lockstep timing; `None` once taken). The vCPU
    /// waits at guest time 0 until the first grant.
    pub fn take_lockstep(&mut self) -> Option<lockstep::RigPort> {
        self.lockstep.take()
    }

    /// Messages the board sent over the I/O link (its `Hello` first), as they arrive.
    pub fn link_events(&self) -> &Receiver<FromBoard> {
        &self.link_events
    }

    /// QEMU's process id.
    pub fn pid(&self) -> u32 {
        self.child.id()
    }

    /// The board's name.
    pub fn name(&self) -> &str {
        &self.name
    }

    /// The run directory holding the UART sockets.
    pub fn run_dir(&self) -> &std::path::Path {
        self.rundir.path()
    }

    /// When QEMU was started (log lines' `host_us` count from here).
    pub fn started(&self) -> Instant {
        self.started
    }

    /// Decoded log lines, as they arrive.
    pub fn logs(&self) -> &Receiver<LogLine> {
        &self.logs
    }

    /// The pseudo-terminal of a UART configured with [`BoardConfig::pty`]: its `/dev/pts/N`
    /// device, to open as a serial port.
    pub fn pty(&self, uart: Uart) -> Option<&std::path::Path> {
        self.ptys[uart as usize].as_ref().map(|(p, _)| p.as_path())
    }

    /// Takes a UART's socket (blocking mode) for the caller to drive; `None` if already taken.
    pub fn take_uart(&mut self, uart: Uart) -> Option<UnixStream> {
        let stream = self.uarts[uart as usize].take()?;
        stream.set_nonblocking(false).ok()?;
        Some(stream)
    }

    /// Reads and discards what the board sends on each UART nobody took, so QEMU never
    /// blocks on a full socket.
    pub fn drain_untaken_uarts(&mut self) {
        for (uart, slot) in self.uarts.iter_mut().enumerate() {
            if let Some(mut stream) = slot.take() {
                let _ = stream.set_nonblocking(false);
                let name = format!("{}-uart{uart}", self.name);
                let _ = std::thread::Builder::new().name(name).spawn(move || {
                    let mut buf = [0u8; 256];
                    while matches!(stream.read(&mut buf), Ok(n) if n > 0) {}
                });
            }
        }
    }

    /// The exit, if QEMU has stopped.
    pub fn try_exit(&mut self) -> Option<Exit> {
        if self.exit.is_none() {
            if let Ok(Some(status)) = self.child.try_wait() {
                self.exit = Some(exit_of(status));
            }
        }
        self.exit
    }

    /// Stops QEMU (SIGTERM, then SIGKILL after a second) unless it already stopped.
    pub fn stop(&mut self) -> Exit {
        if let Some(exit) = self.try_exit() {
            return exit;
        }
        // A vCPU parked at the barrier keeps QEMU from acting on SIGTERM: let it run.
        if let Some(region) = &self.region {
            region.release();
        }
        // SAFETY: plain kill(2) on our own child's pid.
        unsafe { libc::kill(self.child.id() as libc::pid_t, libc::SIGTERM) };
        let deadline = Instant::now() + Duration::from_secs(1);
        while Instant::now() < deadline {
            if let Ok(Some(_)) = self.child.try_wait() {
                self.exit = Some(Exit::Stopped);
                return Exit::Stopped;
            }
            std::thread::sleep(Duration::from_millis(5));
        }
        let _ = self.child.kill();
        let _ = self.child.wait();
        self.exit = Some(Exit::Stopped);
        Exit::Stopped
    }
}

impl Drop for QemuBoard {
    fn drop(&mut self) {
        self.stop();
    }
}

fn exit_of(status: ExitStatus) -> Exit {
    match status.code() {
        Some(code) => Exit::Code(code),
        None => Exit::Stopped,
    }
}

/// Why QEMU exited during start-up, from what it printed.
fn early_exit(child: &mut Child, status: ExitStatus) -> QemuError {
    let mut stderr = String::new();
    if let Some(mut err) = child.stderr.take() {
        let _ = err.read_to_string(&mut stderr);
    }
    let stderr = stderr
        .lines()
        .filter(|l| !QEMU_NOISE.contains(&l.trim()))
        .collect::<Vec<_>>()
        .join("; ");
    if let Some(e) = crate::plugin::explain_plugin_failure(&stderr) {
        return e;
    }
    QemuError::ExitedEarly { status, stderr }
}

/// Accepts QEMU's connection on one UART socket, watching for QEMU dying meanwhile.
fn accept(
    listener: &UnixListener,
    child: &mut Child,
    uart: usize,
) -> Result<UnixStream, QemuError> {
    let deadline = Instant::now() + CONNECT_TIMEOUT;
    loop {
        match listener.accept() {
            Ok((stream, _)) => return Ok(stream),
            Err(e) if e.kind() == std::io::ErrorKind::WouldBlock => {}
            Err(e) => return Err(io(format!("accepting UART{uart}"))(e)),
        }
        if let Ok(Some(status)) = child.try_wait() {
            return Err(early_exit(child, status));
        }
        if Instant::now() > deadline {
            return Err(QemuError::ConnectTimeout {
                uart,
                secs: CONNECT_TIMEOUT.as_secs(),
            });
        }
        std::thread::sleep(Duration::from_millis(1));
    }
}

/// Plays the board's pins on the I/O link: answers each `Hello` (the board has just reset and
/// configured its UART) with the straps, and forwards every message. Sending the straps only
/// when asked matters: QEMU's PL011 drops its FIFO when the firmware configures the UART, so
/// bytes sent before that would be lost.
fn serve_link(mut link: UnixStream, straps: Straps, wfi: bool, events: Sender<FromBoard>) {
    let mut decoder = io_link::Decoder::<FromBoard>::new();
    let mut buf = [0u8; 256];
    loop {
        let n = match link.read(&mut buf) {
            Ok(0) | Err(_) => return,
            Ok(n) => n,
        };
        for &byte in &buf[..n] {
            match decoder.push(byte) {
                Some(Ok(msg)) => {
                    if let FromBoard::Hello { kind } = &msg {
                        tracing::debug!(?kind, ?straps, "board said hello: sending straps");
                        let mut out = [0u8; io_link::MAX_FRAME];
                        if wfi {
                            let frame = io_link::encode(&ToBoard::IdleWithWfi, &mut out)
                                .expect("IdleWithWfi fits MAX_FRAME");
                            if link.write_all(frame).is_err() {
                                return;
                            }
                        }
                        let frame = io_link::encode(&ToBoard::Straps(straps), &mut out)
                            .expect("a Straps message fits MAX_FRAME");
                        if link.write_all(frame).is_err() {
                            return;
                        }
                    }
                    let _ = events.send(msg);
                }
                Some(Err(e)) => tracing::warn!("I/O link: {e}"),
                None => {}
            }
        }
    }
}

/// Forwards QEMU's stderr lines (minus known noise) as `Qemu` log lines.
pub(crate) fn pump_stderr(stderr: ChildStderr, started: Instant, out: Sender<LogLine>) {
    use std::io::BufRead;
    for line in std::io::BufReader::new(stderr).lines() {
        let Ok(line) = line else { break };
        let line = line.trim();
        if line.is_empty() || QEMU_NOISE.contains(&line) {
            continue;
        }
        let sent = out.send(LogLine {
            host_us: started.elapsed().as_micros() as u64,
            guest_us: None,
            level: None,
            message: line.to_string(),
            module: None,
            source: LineSource::Qemu,
            fields: Vec::new(),
        });
        if sent.is_err() {
            break;
        }
    }
}

/// A pseudo-terminal made for one UART: QEMU gets the master end, the rig opens the slave by
/// its path as it opens a serial adapter.
struct Pty {
    master: std::os::fd::OwnedFd,
    slave: std::os::fd::OwnedFd,
    path: PathBuf,
}

impl Pty {
    fn open() -> std::io::Result<Pty> {
        use std::os::fd::FromRawFd;
        let (mut master, mut slave) = (-1, -1);
        let mut name = [0 as libc::c_char; 64];
        // SAFETY: openpty writes two fds and at most a path of a few bytes into `name`, which
        // is larger than any /dev/pts name.
        let rc = unsafe {
            libc::openpty(
                &mut master,
                &mut slave,
                name.as_mut_ptr(),
                std::ptr::null(),
                std::ptr::null(),
            )
        };
        if rc != 0 {
            return Err(std::io::Error::last_os_error());
        }
        // SAFETY: both fds were just returned by openpty and are owned by nobody else.
        let (master, slave) = unsafe {
            (
                std::os::fd::OwnedFd::from_raw_fd(master),
                std::os::fd::OwnedFd::from_raw_fd(slave),
            )
        };
        for fd in [&master, &slave] {
            use std::os::fd::AsRawFd;
            // Not inherited by other children; QEMU's pre_exec clears it on its master end.
            // SAFETY: plain fcntl on an fd we own.
            if unsafe { libc::fcntl(fd.as_raw_fd(), libc::F_SETFD, libc::FD_CLOEXEC) } != 0 {
                return Err(std::io::Error::last_os_error());
            }
        }
        // SAFETY: openpty wrote a NUL-terminated path.
        let path = unsafe { std::ffi::CStr::from_ptr(name.as_ptr()) };
        Ok(Pty {
            master,
            slave,
            path: PathBuf::from(path.to_string_lossy().into_owned()),
        })
    }

    fn master_fd(&self) -> i32 {
        use std::os::fd::AsRawFd;
        self.master.as_raw_fd()
    }

    fn into_slave(self) -> (PathBuf, std::os::fd::OwnedFd) {
        (self.path, self.slave)
    }
}
