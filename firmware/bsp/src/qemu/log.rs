//! defmt over semihosting, one host write per log frame.
//!
//! defmt's encoder hands its output to the logger a few bytes at a time; `defmt-semihosting`
//! turns each piece into a semihosting `SYS_WRITE`, so one log line costs some 30 traps to
//! QEMU, each a host `write(2)`. Guest time does not advance while the host serves them
//! (`-icount`), so logging every answered poll made guest time fall behind host time. This
//! logger collects the frame in RAM and writes it once when the frame ends.
use core::cell::UnsafeCell;
use core::sync::atomic::{AtomicBool, Ordering};

use cortex_m::register::primask;
use semihosting::io::{Stdout, Write as _};

/// Longest frame written in one piece; longer frames are written in several.
const BUF: usize = 256;

struct State {
    encoder: defmt::Encoder,
    buf: [u8; BUF],
    len: usize,
    out: Option<Stdout>,
    /// Interrupts were enabled when the frame started.
    irq_was_enabled: bool,
}

impl State {
    /// Runs one encoder step whose output is at most `max_out` bytes, straight into `buf`
    /// (written out first if that much room is not left).
    fn encode(
        &mut self,
        max_out: usize,
        step: impl FnOnce(&mut defmt::Encoder, &mut dyn FnMut(&[u8])),
    ) {
        if self.len + max_out > BUF {
            self.flush();
        }
        let State {
            encoder, buf, len, ..
        } = self;
        step(encoder, &mut |bytes: &[u8]| {
            for &b in bytes {
                if let Some(slot) = buf.get_mut(*len) {
                    *slot = b;
                    *len += 1;
                }
            }
        });
    }

    fn flush(&mut self) {
        if self.len == 0 {
            return;
        }
        if self.out.is_none() {
            self.out = semihosting::io::stdout().ok();
        }
        if let Some(out) = self.out.as_mut() {
            let _ = out.write_all(&self.buf[..self.len]);
        }
        self.len = 0;
    }
}

/// Input bytes per encoder step: rzCOBS output is at most about 8/7 of the input, plus a few.
const CHUNK: usize = 64;
/// Bound of the encoder output for one step of `CHUNK` bytes, or for a frame start or end.
const MAX_STEP_OUT: usize = 2 * CHUNK + 8;

struct Shared {
    taken: AtomicBool,
    state: UnsafeCell<State>,
}

// SAFETY: `state` is only touched between `acquire` and `release`, with interrupts disabled
// and `taken` set (single core).
unsafe impl Sync for Shared {}

static LOGGER: Shared = Shared {
    taken: AtomicBool::new(false),
    state: UnsafeCell::new(State {
        encoder: defmt::Encoder::new(),
        buf: [0; BUF],
        len: 0,
        out: None,
        irq_was_enabled: false,
    }),
};

#[defmt::global_logger]
struct Logger;

// SAFETY: frames are serialised by disabling interrupts in `acquire` until `release`.
unsafe impl defmt::Logger for Logger {
    fn acquire() {
        let irq_was_enabled = primask::read().is_active();
        cortex_m::interrupt::disable();
        if LOGGER.taken.swap(true, Ordering::Acquire) {
            panic!("defmt logger taken reentrantly");
        }
        // SAFETY: interrupts are off and `taken` is ours.
        let state = unsafe { &mut *LOGGER.state.get() };
        state.irq_was_enabled = irq_was_enabled;
        state.encode(MAX_STEP_OUT, |e, out| e.start_frame(out));
    }

    unsafe fn flush() {
        // SAFETY: called between acquire and release (defmt's contract).
        let state = unsafe { &mut *LOGGER.state.get() };
        state.flush();
    }

    unsafe fn release() {
        // SAFETY: called after acquire (defmt's contract).
        let state = unsafe { &mut *LOGGER.state.get() };
        state.encode(MAX_STEP_OUT, |e, out| e.end_frame(out));
        state.flush();
        let irq = state.irq_was_enabled;
        LOGGER.taken.store(false, Ordering::Release);
        if irq {
            // SAFETY: restores the state found in `acquire`.
            unsafe { cortex_m::interrupt::enable() };
        }
    }

    unsafe fn write(bytes: &[u8]) {
        // SAFETY: called between acquire and release (defmt's contract).
        let state = unsafe { &mut *LOGGER.state.get() };
        for chunk in bytes.chunks(CHUNK) {
            state.encode(MAX_STEP_OUT, |e, out| e.write(chunk, out));
        }
    }
}
