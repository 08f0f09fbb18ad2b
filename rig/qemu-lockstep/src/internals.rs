//! The QEMU functions the plugin needs beyond the plugin API, to keep the clock across a `wfi`.
//!
//! The plugin API has no clock and no timers. QEMU's own functions are exported from the
//! `qemu-system-arm` binary (Debian's build, as most, exports its symbols); the plugin looks
//! them up at install with `dlsym`, so a QEMU that lacks one still loads the plugin, which then
//! says it cannot sleep and the rig keeps the boards' polling idle. What each is for:
//!
//! - `qemu_clock_get_ns(QEMU_CLOCK_VIRTUAL)` and `icount_get_raw()`: their difference is the
//!   *icount bias*, the only part of QEMU's virtual clock that is not instructions × 8 ns. It
//!   grows only when QEMU jumps its clock while the vCPU sleeps in `wfi` (`-icount
//!   sleep=off`: `icount_start_warp_timer` adds the time to the next timer deadline), so the
//!   plugin's clock is its instruction count × 8 ns plus the bias gained since the start.
//!   Both refuse to be read from inside a translated block ("Bad icount read", when
//!   `current_cpu` is running and cannot do I/O); with `current_cpu` set to null for the call
//!   both use the count as of the last time the vCPU left its execution loop, which cancels
//!   out of their difference (see [`Qemu::bias_ns`]).
//! - `timer_init_full`, `timer_mod_ns`, `timer_del`: the *alarm*, a `QEMU_CLOCK_VIRTUAL` timer
//!   at the rig's horizon. QEMU's jump stops at the earliest timer deadline, so a sleeping
//!   board's clock never passes the horizon; the alarm's callback, in QEMU's main loop, parks
//!   the sleeping board at the barrier.
//! - `icount_update`: bringing QEMU's instruction count up to date before a `wfi` halts the
//!   vCPU (see [`Qemu::icount_update`]).
//! - `qemu_clock_deadline_ns_all`: the guest's next timer deadline (its SysTick), when a
//!   sleeping board wakes on its own; the rig needs it to know the board cannot speak before.
//! - `all_cpu_threads_idle`: the alarm's callback checks the vCPU is halted.
//! - `serial_hd`, `qemu_chr_be_can_write`, `qemu_chr_be_write`, `bql_lock_impl`,
//!   `bql_unlock`: handing a parked board the bytes due to it, as its chardevs would. A board
//!   parked asleep waits in a timer callback with QEMU's big lock held: QEMU's main loop,
//!   which reads the sockets, waits too; and for a running board the socket path costs a
//!   wake-up of QEMU's main loop and a wait for it per injection. So the rig passes the bytes
//!   through the region and the plugin writes them to the UART (taking the big lock from a
//!   block callback, as an MMIO access does).
//! - `qemu_get_cpu`, `cpu_memory_rw_debug`: reading a UART's flag register from the main loop,
//!   where the plugin API's `read_memory_vaddr` has no current vCPU.
use std::ffi::{c_char, c_int, c_void, CStr};

/// `QEMU_CLOCK_VIRTUAL` of `QEMUClockType`.
const QEMU_CLOCK_VIRTUAL: c_int = 1;
/// `SCALE_NS`.
const SCALE_NS: c_int = 1;
/// `QEMU_TIMER_ATTR_ALL`.
const QEMU_TIMER_ATTR_ALL: c_int = -1;
/// Room for a `QEMUTimer` (48 bytes in QEMU 10; the plugin never reads it).
const TIMER_WORDS: usize = 16;

extern "C" {
    fn dlsym(handle: *mut c_void, symbol: *const c_char) -> *mut c_void;
}

/// glibc's `RTLD_DEFAULT`: search the executable and its libraries.
const RTLD_DEFAULT: *mut c_void = std::ptr::null_mut();

/// A timer callback (`QEMUTimerCB`).
pub type TimerCb = unsafe extern "C" fn(opaque: *mut c_void);

/// QEMU's functions, found at install.
pub struct Qemu {
    clock_get_ns: unsafe extern "C" fn(c_int) -> i64,
    icount_get_raw: unsafe extern "C" fn() -> i64,
    deadline_ns_all: unsafe extern "C" fn(c_int, c_int) -> i64,
    timer_init_full:
        unsafe extern "C" fn(*mut c_void, *mut c_void, c_int, c_int, c_int, TimerCb, *mut c_void),
    timer_mod_ns: unsafe extern "C" fn(*mut c_void, i64),
    timer_del: unsafe extern "C" fn(*mut c_void),
    get_cpu: unsafe extern "C" fn(c_int) -> *mut c_void,
    all_idle: unsafe extern "C" fn() -> bool,
    serial_hd: unsafe extern "C" fn(c_int) -> *mut c_void,
    icount_update: unsafe extern "C" fn(*mut c_void),
    bql_lock: unsafe extern "C" fn(*const c_char, c_int),
    bql_unlock: unsafe extern "C" fn(),
    chr_be_can_write: unsafe extern "C" fn(*mut c_void) -> c_int,
    chr_be_write: unsafe extern "C" fn(*mut c_void, *const u8, c_int),
    memory_rw_debug: unsafe extern "C" fn(*mut c_void, u64, *mut c_void, usize, bool) -> c_int,
    /// `current_cpu` is a thread-local of QEMU's: its address differs per thread, so it is
    /// looked up from the vCPU thread the first time it is needed there.
    current_cpu: std::sync::OnceLock<usize>,
}

fn find(name: &CStr) -> Result<*mut c_void, String> {
    // SAFETY: a valid C string; RTLD_DEFAULT searches the process's global scope.
    let p = unsafe { dlsym(RTLD_DEFAULT, name.as_ptr()) };
    if p.is_null() {
        Err(name.to_string_lossy().into_owned())
    } else {
        Ok(p)
    }
}

/// The function `name`, as the function pointer type `F`.
///
/// # Safety
/// `F` must be an `unsafe extern "C" fn` type matching the C function's signature.
unsafe fn sym<F: Copy>(name: &CStr) -> Result<F, String> {
    const { assert!(std::mem::size_of::<F>() == std::mem::size_of::<*mut c_void>()) };
    let p = find(name)?;
    // SAFETY: a non-null function address, reinterpreted as the caller's pointer type.
    Ok(unsafe { std::mem::transmute_copy::<*mut c_void, F>(&p) })
}

impl Qemu {
    /// Looks the functions up; the name of the first one missing otherwise.
    pub fn find() -> Result<Qemu, String> {
        // SAFETY: each symbol is the QEMU function of that name, whose C signature the field
        // type spells (QEMU 10.0's include/qemu/timer.h, exec/cpu-common.h, sysemu/cpu-timers.h).
        unsafe {
            Ok(Qemu {
                clock_get_ns: sym(c"qemu_clock_get_ns")?,
                icount_get_raw: sym(c"icount_get_raw")?,
                deadline_ns_all: sym(c"qemu_clock_deadline_ns_all")?,
                timer_init_full: sym(c"timer_init_full")?,
                timer_mod_ns: sym(c"timer_mod_ns")?,
                timer_del: sym(c"timer_del")?,
                get_cpu: sym(c"qemu_get_cpu")?,
                all_idle: sym(c"all_cpu_threads_idle")?,
                serial_hd: sym(c"serial_hd")?,
                icount_update: sym(c"icount_update")?,
                bql_lock: sym(c"bql_lock_impl")?,
                bql_unlock: sym(c"bql_unlock")?,
                chr_be_can_write: sym(c"qemu_chr_be_can_write")?,
                chr_be_write: sym(c"qemu_chr_be_write")?,
                memory_rw_debug: sym(c"cpu_memory_rw_debug")?,
                current_cpu: {
                    find(c"current_cpu")?;
                    std::sync::OnceLock::new()
                },
            })
        }
    }

    /// The icount bias (ns): QEMU's virtual clock minus its instruction count × 8 ns. Callable
    /// from the vCPU thread inside a block (`in_vcpu`) and from the main loop. QEMU changes
    /// the bias only while every vCPU sleeps, so the two reads agree.
    pub fn bias_ns(&self, in_vcpu: bool) -> i64 {
        let slot = in_vcpu.then(|| {
            *self.current_cpu.get_or_init(|| {
                // SAFETY: dlsym of a thread-local returns this thread's instance.
                unsafe { dlsym(RTLD_DEFAULT, c"current_cpu".as_ptr()) as usize }
            }) as *mut *mut c_void
        });
        // SAFETY: `slot` is this thread's `current_cpu`; it is restored before returning, and
        // nothing else runs on this thread meanwhile. The clock functions take QEMU's seqlock.
        unsafe {
            let saved = slot.map(|s| std::mem::replace(&mut *s, std::ptr::null_mut()));
            let v = (self.clock_get_ns)(QEMU_CLOCK_VIRTUAL);
            let raw = (self.icount_get_raw)();
            if let (Some(s), Some(saved)) = (slot, saved) {
                *s = saved;
            }
            v - raw * lockstep::NS_PER_INSN as i64
        }
    }

    /// QEMU's instruction count as of the last time the vCPU left its execution loop
    /// (call from the main loop).
    pub fn icount_raw(&self) -> i64 {
        // SAFETY: from the main loop `current_cpu` is null: a plain read under the seqlock.
        unsafe { (self.icount_get_raw)() }
    }

    /// Time to the earliest `QEMU_CLOCK_VIRTUAL` deadline, ns; `None` when no timer is armed
    /// (call from the main loop).
    pub fn next_deadline_ns(&self) -> Option<u64> {
        // SAFETY: no preconditions from the main loop.
        let d = unsafe { (self.deadline_ns_all)(QEMU_CLOCK_VIRTUAL, QEMU_TIMER_ATTR_ALL) };
        u64::try_from(d).ok()
    }

    /// A new, unarmed `QEMU_CLOCK_VIRTUAL` timer of the main loop calling `cb(opaque)`.
    pub fn timer(&'static self, cb: TimerCb, opaque: *mut c_void) -> Timer {
        let storage: &'static mut [u64; TIMER_WORDS] = Box::leak(Box::new([0; TIMER_WORDS]));
        let ts = storage.as_mut_ptr().cast::<c_void>();
        // SAFETY: `ts` has room for a QEMUTimer and lives for the process; a null group is the
        // main loop's.
        unsafe {
            (self.timer_init_full)(
                ts,
                std::ptr::null_mut(),
                QEMU_CLOCK_VIRTUAL,
                SCALE_NS,
                0,
                cb,
                opaque,
            );
        }
        Timer { qemu: self, ts }
    }

    /// Whether every vCPU is halted with nothing to do (call with the big lock held).
    pub fn all_idle(&self) -> bool {
        // SAFETY: no preconditions beyond the lock.
        unsafe { (self.all_idle)() }
    }

    /// Adds what the vCPU has executed of its current run to QEMU's instruction count (call
    /// from the vCPU thread inside a block). QEMU otherwise adds it when the vCPU leaves its
    /// execution loop; a clock jump computed in between would overshoot by it.
    pub fn icount_update(&self) {
        // SAFETY: vCPU 0 is the one running this block; `icount_update` takes QEMU's clock
        // seqlock itself.
        unsafe {
            let cpu = (self.get_cpu)(0);
            if !cpu.is_null() {
                (self.icount_update)(cpu);
            }
        }
    }

    /// Runs `f` with QEMU's big lock held (call from the vCPU thread inside a block, where
    /// it is not: MMIO accesses take it the same way).
    pub fn with_big_lock<R>(&self, f: impl FnOnce() -> R) -> R {
        // SAFETY: not held by this thread here; released before returning.
        unsafe { (self.bql_lock)(c"qemu-lockstep".as_ptr(), 0) };
        let r = f();
        // SAFETY: taken above.
        unsafe { (self.bql_unlock)() };
        r
    }

    /// Hands `bytes` to the device behind `-serial` number `uart`, as its chardev would when
    /// they arrive (call with the big lock held); how many it took (the UART's receive FIFO
    /// takes what it has room for).
    pub fn serial_receive(&self, uart: usize, bytes: &[u8]) -> usize {
        // SAFETY: `serial_hd` returns the chardev of `-serial` n or null; the big lock is held.
        unsafe {
            let chr = (self.serial_hd)(uart as c_int);
            if chr.is_null() {
                return 0;
            }
            let room = usize::try_from((self.chr_be_can_write)(chr)).unwrap_or(0);
            let n = bytes.len().min(room);
            if n > 0 {
                (self.chr_be_write)(chr, bytes.as_ptr(), n as c_int);
            }
            n
        }
    }

    /// Reads 4 bytes of guest memory (an MMIO register) from the main loop.
    pub fn read_u32(&self, addr: u64) -> u32 {
        let mut buf = [0u8; 4];
        // SAFETY: vCPU 0 exists once the machine runs; the buffer holds 4 bytes.
        unsafe {
            let cpu = (self.get_cpu)(0);
            if !cpu.is_null() {
                (self.memory_rw_debug)(cpu, addr, buf.as_mut_ptr().cast(), 4, false);
            }
        }
        u32::from_le_bytes(buf)
    }
}

/// A QEMU timer on the virtual clock.
pub struct Timer {
    qemu: &'static Qemu,
    ts: *mut c_void,
}

// SAFETY: QEMU's timer functions are thread-safe (each timer list has its own lock).
unsafe impl Send for Timer {}
// SAFETY: as above.
unsafe impl Sync for Timer {}

impl Timer {
    /// Arms it at QEMU virtual time `at_ns` (re-arms if armed).
    pub fn set(&self, at_ns: i64) {
        // SAFETY: an initialised timer.
        unsafe { (self.qemu.timer_mod_ns)(self.ts, at_ns) }
    }

    /// Disarms it.
    pub fn clear(&self) {
        // SAFETY: an initialised timer.
        unsafe { (self.qemu.timer_del)(self.ts) }
    }
}
