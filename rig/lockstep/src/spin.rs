//! Waiting on the other side of the barrier: spin briefly, then yield the CPU.
//!
//! On this kind of 2-CPU VM, waking a thread blocked in the kernel costs 50-70 µs, five times a
//! whole 10 µs quantum; so both sides poll shared memory. Threads that spin without yielding
//! stall each other for milliseconds as soon as they outnumber the CPUs (two QEMU vCPU threads
//! and the rig on two CPUs), so after [`SPINS`] polls a waiter calls `sched_yield`; and a wait
//! that lasts longer than [`YIELD_WINDOW`] (other boards still running a long step) sleeps on
//! a futex in the shared region, so that waiting boards leave the CPUs to the running ones.
use std::sync::atomic::{AtomicU32, Ordering};
use std::time::{Duration, Instant};

/// How long a waiter yields before it sleeps on the futex, when sleeping is on.
pub const YIELD_WINDOW: Duration = Duration::from_micros(50);

/// Whether barrier waiters should sleep at all: only when the threads that take part in the
/// lockstep (`threads`: each board's vCPU and the rig's coordinator) outnumber the CPUs by more
/// than one (the coordinator mostly waits while the boards run). Measured on 2 CPUs: the seed
/// scenario (two boards) runs 1.06-1.19x real time yielding and 0.98x sleeping, as a futex
/// wake-up costs 50-70 µs; four boards run 0.62x sleeping, far less yielding, as waiting boards
/// that yield still take CPU time from the boards that run.
pub fn should_sleep(threads: usize) -> bool {
    let cpus = std::thread::available_parallelism().map_or(1, |n| n.get());
    threads > cpus + 1
}

/// A futex word in the shared region and the waiter's "I sleep" flag.
#[derive(Clone, Copy)]
pub struct Futex<'a> {
    /// Bumped by the waker after each change the waiter may wait for.
    pub word: &'a AtomicU32,
    /// Set by the waiter while it may sleep.
    pub sleeping: &'a AtomicU32,
}

impl Futex<'_> {
    /// The waker's side: call after making the change visible.
    pub fn wake(&self) {
        self.word.fetch_add(1, Ordering::SeqCst);
        if self.sleeping.load(Ordering::SeqCst) != 0 {
            // SAFETY: FUTEX_WAKE on a word of a shared mapping (not PRIVATE: two processes).
            unsafe {
                libc::syscall(
                    libc::SYS_futex,
                    self.word.as_ptr(),
                    libc::FUTEX_WAKE,
                    i32::MAX,
                    std::ptr::null::<libc::timespec>(),
                );
            }
        }
    }

    fn sleep(&self, seen: u32) {
        let timeout = libc::timespec {
            tv_sec: 0,
            tv_nsec: 1_000_000,
        };
        // SAFETY: FUTEX_WAIT on a word of a shared mapping, with a timeout.
        unsafe {
            libc::syscall(
                libc::SYS_futex,
                self.word.as_ptr(),
                libc::FUTEX_WAIT,
                seen,
                &timeout as *const libc::timespec,
            );
        }
    }
}

/// The sleep window stored in a region (`0`: never sleep).
pub fn sleep_after(ns: &std::sync::atomic::AtomicU64) -> Option<Duration> {
    match ns.load(Ordering::Relaxed) {
        0 => None,
        n => Some(Duration::from_nanos(n)),
    }
}

/// Like [`wait_until`], then sleeping on `futex` once the wait outlasts [`YIELD_WINDOW`].
/// Returns (yields, slept).
pub fn wait_or_sleep(
    mut ready: impl FnMut() -> bool,
    mut check: impl FnMut(Duration) -> bool,
    futex: Futex<'_>,
    sleep_after: Option<Duration>,
) -> Result<(u64, bool), Duration> {
    let Some(window) = sleep_after else {
        return wait_until(ready, check).map(|y| (y, false));
    };
    for _ in 0..SPINS {
        if ready() {
            return Ok((0, false));
        }
        std::hint::spin_loop();
    }
    let start = Instant::now();
    let mut yields = 0u64;
    while start.elapsed() < window {
        if ready() {
            return Ok((yields, false));
        }
        // SAFETY: no preconditions.
        unsafe { libc::sched_yield() };
        yields += 1;
    }
    futex.sleeping.store(1, Ordering::SeqCst);
    let result = loop {
        let seen = futex.word.load(Ordering::SeqCst);
        if ready() {
            break Ok((yields, true));
        }
        let elapsed = start.elapsed();
        if elapsed >= Duration::from_millis(1) && !check(elapsed) {
            break Err(elapsed);
        }
        futex.sleep(seen);
    };
    futex.sleeping.store(0, Ordering::SeqCst);
    result
}

/// Polls before the first `sched_yield`.
pub const SPINS: u32 = 200;

/// Waits until `ready()` holds. Returns the number of yields it took, or `Err(elapsed)` once
/// `check()` (called about every millisecond of waiting) returns `false`.
pub fn wait_until(
    mut ready: impl FnMut() -> bool,
    mut check: impl FnMut(Duration) -> bool,
) -> Result<u64, Duration> {
    for _ in 0..SPINS {
        if ready() {
            return Ok(0);
        }
        std::hint::spin_loop();
    }
    let start = Instant::now();
    let mut yields = 0u64;
    let mut next_check = 1u64;
    loop {
        if ready() {
            return Ok(yields);
        }
        // SAFETY: sched_yield has no preconditions.
        unsafe { libc::sched_yield() };
        yields += 1;
        if yields >= next_check {
            next_check = yields + 64;
            let elapsed = start.elapsed();
            if elapsed >= Duration::from_millis(1) && !check(elapsed) {
                return Err(elapsed);
            }
        }
    }
}
