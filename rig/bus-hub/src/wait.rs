//! Real-time waiting: epoll on the node fds plus a timerfd for the next deadline.
//!
//! The hub thread sleeps in `epoll_wait` until a node fd is readable or the timerfd fires
//! [`HubConfig::spin_ns`] before the deadline; the timer slack of the thread is set to 1 ns so the
//! kernel does not coalesce the wake-up (default slack is 50 µs). The last `spin_ns` are spent
//! polling epoll with a zero timeout, so bytes arriving meanwhile are still timestamped promptly.

use std::os::unix::io::{BorrowedFd, RawFd};
use std::time::Duration;

use nix::sys::epoll::{Epoll, EpollCreateFlags, EpollEvent, EpollFlags, EpollTimeout};
use nix::sys::time::TimeSpec;
use nix::sys::timerfd::{ClockId, Expiration, TimerFd, TimerFlags, TimerSetTimeFlags};

use crate::clock::Clock;
use crate::hub::{HubConfig, HubError};

const TIMER_TOKEN: u64 = u64::MAX;

/// Waits on node fds and a deadline (see the module documentation); a hub's own run loop uses
/// it, and so does a runner that steps several hubs on host time.
pub struct Waiter {
    epoll: Epoll,
    timer: TimerFd,
    registered: Vec<RawFd>,
    events: Vec<EpollEvent>,
}

fn os(action: &'static str) -> impl FnOnce(nix::Error) -> HubError {
    move |source| HubError::Os { action, source }
}

impl Waiter {
    /// A waiter watching nothing yet.
    pub fn new() -> Result<Self, HubError> {
        if let Err(e) = nix::sys::prctl::set_timerslack(1) {
            tracing::warn!(error = %e, "cannot set timer slack to 1 ns; deadlines may be late");
        }
        let epoll =
            Epoll::new(EpollCreateFlags::EPOLL_CLOEXEC).map_err(os("create an epoll instance"))?;
        let timer = TimerFd::new(
            ClockId::CLOCK_MONOTONIC,
            TimerFlags::TFD_NONBLOCK | TimerFlags::TFD_CLOEXEC,
        )
        .map_err(os("create a timerfd"))?;
        epoll
            .add(&timer, EpollEvent::new(EpollFlags::EPOLLIN, TIMER_TOKEN))
            .map_err(os("register the timerfd with epoll"))?;
        Ok(Self {
            epoll,
            timer,
            registered: Vec::new(),
            events: vec![EpollEvent::empty(); 64],
        })
    }

    /// Watches `fd` for input. The fd must stay open while it is registered.
    pub fn register(&mut self, fd: RawFd, token: u64) -> Result<(), HubError> {
        // SAFETY: the fd belongs to a node owned by the hub, which outlives this waiter (the
        // waiter lives only inside `Hub::run_until`, which borrows the hub mutably).
        let bfd = unsafe { BorrowedFd::borrow_raw(fd) };
        self.epoll
            .add(bfd, EpollEvent::new(EpollFlags::EPOLLIN, token))
            .map_err(os("register a node fd with epoll"))?;
        self.registered.push(fd);
        Ok(())
    }

    /// Stops watching `fd`.
    pub fn deregister(&mut self, fd: RawFd) {
        if let Some(pos) = self.registered.iter().position(|&f| f == fd) {
            self.registered.swap_remove(pos);
            // SAFETY: as in `register`; the node (and its fd) is still owned by the hub.
            let bfd = unsafe { BorrowedFd::borrow_raw(fd) };
            if let Err(e) = self.epoll.delete(bfd) {
                tracing::debug!(fd, error = %e, "epoll delete of a departed node failed");
            }
        }
    }

    /// Waits until `deadline_ns` (run time of `clock`), a node fd is readable, or the idle cap.
    pub fn wait_real(
        &mut self,
        clock: &dyn Clock,
        deadline_ns: Option<u64>,
        cfg: &HubConfig,
    ) -> Result<(), HubError> {
        let now = clock.now_ns();
        let deadline = deadline_ns.unwrap_or(now + cfg.idle_wait_ns);
        if deadline <= now {
            return Ok(());
        }
        let remaining = deadline - now;
        if remaining > cfg.spin_ns {
            let until_spin = remaining - cfg.spin_ns;
            let sleep = until_spin.min(cfg.idle_wait_ns).max(1);
            self.timer
                .set(
                    Expiration::OneShot(TimeSpec::from_duration(Duration::from_nanos(sleep))),
                    TimerSetTimeFlags::empty(),
                )
                .map_err(os("arm the timerfd"))?;
            let n = self.epoll_wait(EpollTimeout::NONE)?;
            let fired = self.events[..n].iter().any(|e| e.data() == TIMER_TOKEN);
            if !fired || n > 1 {
                // Woken by a node: disarm so a stale expiry does not wake the next wait early.
                self.timer.unset().map_err(os("disarm the timerfd"))?;
            }
            self.drain_timer();
            if self.events[..n].iter().any(|e| e.data() != TIMER_TOKEN) {
                return Ok(());
            }
            if deadline_ns.is_none() || sleep < until_spin {
                // Idle cap reached before the spin window: let the caller look at its stop flag.
                return Ok(());
            }
        }
        // Spin phase: short, and still watching the fds.
        while clock.now_ns() < deadline {
            let n = self.epoll_wait(EpollTimeout::ZERO)?;
            if self.events[..n].iter().any(|e| e.data() != TIMER_TOKEN) {
                return Ok(());
            }
            std::hint::spin_loop();
        }
        Ok(())
    }

    fn epoll_wait(&mut self, timeout: EpollTimeout) -> Result<usize, HubError> {
        loop {
            match self.epoll.wait(&mut self.events, timeout) {
                Ok(n) => return Ok(n),
                Err(nix::Error::EINTR) => continue,
                Err(e) => return Err(os("wait in epoll")(e)),
            }
        }
    }

    fn drain_timer(&self) {
        let mut buf = [0u8; 8];
        // Non-blocking: EAGAIN when it had not fired; nothing to do either way.
        let _ = nix::unistd::read(&self.timer, &mut buf);
    }
}
