//! Waiting on the other side of the barrier: spin briefly, then yield the CPU.
//!
//! On this kind of 2-CPU VM, waking a thread blocked in the kernel costs 50-70 µs, five times a
//! whole 10 µs quantum; so both sides poll shared memory. Threads that spin without yielding
//! stall each other for milliseconds as soon as they outnumber the CPUs (two QEMU vCPU threads
//! and the rig on two CPUs), so after [`SPINS`] polls a waiter calls `sched_yield`.
use std::time::{Duration, Instant};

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
