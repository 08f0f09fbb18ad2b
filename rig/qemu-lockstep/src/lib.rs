//! # qemu-lockstep: the rig's QEMU TCG plugin
//!
//! Loaded with `-plugin libqemu_lockstep.so,shm=PATH` into a `qemu-system-arm -icount shift=3`
//! board, it makes the vCPU keep the rig's virtual clock:
//!
//! - **Clock.** An inline per-vCPU counter adds 1 per executed instruction (per instruction,
//!   not per block: a block that leaves early at an MMIO access must not count the
//!   instructions it skipped). Guest time is that count × 8 ns, which is also QEMU's own
//!   virtual clock as long as the guest never sleeps in `wfi` (see below).
//! - **Barrier.** A second counter, the *gate*, adds each block's size at block entry; a
//!   conditional callback fires when it crosses a fixed threshold, which the callback re-arms
//!   so that it fires at the entry of the block that would reach the rig's horizon. There the
//!   vCPU parks (writes its time, spins, then yields) until the rig grants the next horizon.
//!   Between horizons the vCPU runs at full speed with two inline additions per block.
//! - **Transmit stamps.** A memory callback on every store checks for the data register of
//!   UART0..2 (0x4000C000, 0x4000D000, 0x4000E000) and pushes (time, UART, byte) into the
//!   shared ring; the rig puts each byte on its wire at that time.
//! - **Receive synchronisation.** When the grant asks for it, the plugin reads the flag
//!   register of each UART the rig has just written to before resuming (see `lockstep`).
//! - **Sleep (`wfi`).** With `sleep=off`, a `wfi` lets QEMU jump its virtual clock to the next
//!   timer deadline without executing instructions. The plugin keeps the one clock across it
//!   ([`sleep`]): its clock is instructions × 8 ns plus what QEMU jumped (the icount bias,
//!   read back after each sleep); an *alarm* timer at the horizon stops every jump there; and
//!   a board still asleep at the horizon parks from QEMU's main loop, telling the rig when its
//!   own timer wakes it, so the rig can step the run to that time at once. Where this QEMU
//!   lacks what it needs ([`internals`]), the plugin says so in the region and the rig keeps
//!   the board layer's polling idle; the plugin counts every `wfi` and the rig reports them.
//!
//! Needs QEMU's plugin API v4 (QEMU 9.2 or later; Debian 12 has it in bookworm-backports).
#![allow(clippy::missing_safety_doc)]

use std::ffi::{c_char, c_int, c_uint, c_void, CStr};
use std::sync::atomic::Ordering::Relaxed;
use std::sync::OnceLock;

mod internals;
mod sleep;

use lockstep::{PluginPort, Region, NS_PER_INSN};
use qemu_plugin_sys::*;

/// The API version this plugin was built against; QEMU refuses to load an older or newer one
/// it does not support and says so.
#[no_mangle]
pub static qemu_plugin_version: c_int = QEMU_PLUGIN_VERSION as c_int;

/// The gate's threshold: the callback fires when the gate counter reaches it.
const GATE: u64 = 1 << 62;

/// UART data registers (UART0, UART1, UART2 of the lm3s6965).
pub(crate) const UART_DR: [u64; 3] = [0x4000_C000, 0x4000_D000, 0x4000_E000];
/// Offset of the flag register from the data register.
pub(crate) const UART_FR: u64 = 0x18;

pub(crate) struct State {
    pub(crate) port: std::sync::Mutex<PluginPort>,
    icount: qemu_plugin_u64,
    gate: qemu_plugin_u64,
    pub(crate) horizon_ns: std::sync::atomic::AtomicU64,
    pub(crate) released: std::sync::atomic::AtomicBool,
    /// Keeping the clock across `wfi`, when this QEMU allows it.
    pub(crate) sleep: Option<sleep::Sleep>,
}

// SAFETY: the scoreboard handles are plain pointers QEMU keeps alive for the plugin's life.
unsafe impl Send for State {}
// SAFETY: as above; the port is behind a mutex (only the single vCPU thread takes it).
unsafe impl Sync for State {}

static STATE: OnceLock<State> = OnceLock::new();

pub(crate) fn out(msg: &str) {
    if let Ok(c) = std::ffi::CString::new(format!("qemu-lockstep: {msg}\n")) {
        // SAFETY: a valid C string.
        unsafe { qemu_plugin_outs(c.as_ptr()) };
    }
}

pub(crate) fn state() -> &'static State {
    STATE.get().expect("the plugin is installed")
}

pub(crate) fn icount(s: &State, vcpu: c_uint) -> u64 {
    // SAFETY: the scoreboard entry is valid for vcpu indices QEMU passes.
    unsafe { qemu_plugin_u64_get(s.icount, vcpu) }
}

/// The one clock on the vCPU: instructions × 8 ns plus the time slept.
fn now_ns(s: &State, vcpu: c_uint) -> u64 {
    icount(s, vcpu) * NS_PER_INSN + s.sleep.as_ref().map_or(0, |z| z.slept_ns.load(Relaxed))
}

/// Reads UART `u`'s flag register through QEMU. The read takes QEMU's big lock, so it also
/// waits for a chardev handler in progress (see the crate docs).
pub(crate) fn read_flags(u: usize) -> u32 {
    extern "C" {
        fn g_byte_array_new() -> *mut GByteArray;
        fn g_byte_array_free(array: *mut GByteArray, free_segment: c_int) -> *mut u8;
    }
    // SAFETY: glib is linked into QEMU; the array is freed below; `data` holds `len` bytes.
    unsafe {
        let buf = g_byte_array_new();
        let ok = qemu_plugin_read_memory_vaddr(UART_DR[u] + UART_FR, buf, 4);
        let mut fr = [0u8; 4];
        if ok && (*buf).len >= 4 {
            std::ptr::copy_nonoverlapping((*buf).data, fr.as_mut_ptr(), 4);
        }
        g_byte_array_free(buf, 1);
        u32::from_le_bytes(fr)
    }
}

/// Parks the running vCPU at `t` (with the watched UARTs' flags) until the next grant; the
/// new horizon, or `None` once the rig released the node.
fn park_running(s: &State, t: u64) -> Option<u64> {
    let mut port = s.port.lock().unwrap_or_else(|e| e.into_inner());
    let watched = port.watched();
    for u in 0..UART_DR.len() {
        if watched & (1 << u) != 0 {
            port.publish_flags(u, read_flags(u));
        }
    }
    match port.park(t) {
        Some(grant) => {
            for u in 0..UART_DR.len() {
                if grant.sync_mask & (1 << u) != 0 {
                    read_flags(u);
                }
            }
            // Bytes the rig staged in the region go into the UARTs now, at the parked
            // instruction (a board whose QEMU has the functions, see `internals`).
            if let Some(z) = &s.sleep {
                z.receive_staged(&port, true);
            }
            s.horizon_ns.store(grant.horizon_ns, Relaxed);
            Some(grant.horizon_ns)
        }
        None => {
            s.released.store(true, Relaxed);
            None
        }
    }
}

/// The gate callback: at the entry of a block of `n` instructions that would reach the
/// horizon. Parks if the horizon is reached, then re-arms the gate.
unsafe extern "C" fn on_gate(vcpu: c_uint, udata: *mut c_void) {
    let s = state();
    let n = udata as u64;
    if let Some(z) = &s.sleep {
        // The first block after a `wfi`: account what QEMU's clock jumped meanwhile.
        z.woke(s);
    }
    let t = now_ns(s, vcpu);
    let mut horizon = s.horizon_ns.load(std::sync::atomic::Ordering::Relaxed);
    if t >= horizon {
        if s.released.load(std::sync::atomic::Ordering::Relaxed) {
            // SAFETY: valid scoreboard entry; the gate never fires again.
            unsafe { qemu_plugin_u64_set(s.gate, vcpu, 0) };
            return;
        }
        match park_running(s, t) {
            Some(h) => horizon = h,
            None => {
                // SAFETY: valid scoreboard entry; the gate never fires again.
                unsafe { qemu_plugin_u64_set(s.gate, vcpu, 0) };
                return;
            }
        }
    }
    // Instructions until the horizon; this block (n) is about to run. Fire again at the
    // entry of the block that would reach it (or at the next entry if this one does).
    let remaining = horizon.saturating_sub(t).div_ceil(NS_PER_INSN);
    let ahead = remaining.saturating_sub(n).max(1);
    // SAFETY: valid scoreboard entry.
    unsafe { qemu_plugin_u64_set(s.gate, vcpu, GATE - ahead) };
}

/// A store: if it hits a UART data register, stamp and record the byte.
unsafe extern "C" fn on_store(
    vcpu: c_uint,
    info: qemu_plugin_meminfo_t,
    vaddr: u64,
    _udata: *mut c_void,
) {
    let Some(u) = UART_DR.iter().position(|&dr| vaddr & !3 == dr) else {
        return;
    };
    let s = state();
    // SAFETY: `info` is the access QEMU reports.
    let value = unsafe { qemu_plugin_mem_get_value(info) };
    // SAFETY: every variant is at least a u8 in the same place (little-endian host).
    let byte = unsafe { value.data.u8_ };
    let t = now_ns(s, vcpu);
    let port = s.port.lock().unwrap_or_else(|e| e.into_inner());
    port.push_tx(t, u as u32, byte);
}

/// Before a `wfi` executes: count it and, when the board may sleep, arm the alarm at the
/// horizon and make the next block's entry (after the wake) account the sleep.
unsafe extern "C" fn on_wfi(vcpu: c_uint, _udata: *mut c_void) {
    let s = state();
    s.port.lock().unwrap_or_else(|e| e.into_inner()).count_wfi();
    let Some(z) = &s.sleep else { return };
    if s.released.load(Relaxed) {
        return;
    }
    let now = now_ns(s, vcpu);
    let mut horizon = s.horizon_ns.load(Relaxed);
    if now >= horizon {
        // A block may run past the horizon: park before sleeping, as its gate would have.
        match park_running(s, now) {
            Some(h) => horizon = h,
            None => return,
        }
    }
    z.going_to_sleep(horizon);
    // SAFETY: valid scoreboard entry: the next block entry fires the gate.
    unsafe { qemu_plugin_u64_set(s.gate, vcpu, GATE - 1) };
}

/// Thumb `wfi` (16-bit 0xBF30; 32-bit F3AF 8003).
fn is_wfi(bytes: &[u8]) -> bool {
    matches!(bytes, [0x30, 0xBF]) || matches!(bytes, [0xAF, 0xF3, 0x03, 0x80])
}

unsafe extern "C" fn on_tb_trans(_id: qemu_plugin_id_t, tb: *mut qemu_plugin_tb) {
    let s = state();
    // SAFETY: `tb` is the block QEMU is translating; every handle below comes from it.
    unsafe {
        let n = qemu_plugin_tb_n_insns(tb);
        qemu_plugin_register_vcpu_tb_exec_inline_per_vcpu(
            tb,
            qemu_plugin_op::QEMU_PLUGIN_INLINE_ADD_U64,
            s.gate,
            n as u64,
        );
        qemu_plugin_register_vcpu_tb_exec_cond_cb(
            tb,
            Some(on_gate),
            qemu_plugin_cb_flags::QEMU_PLUGIN_CB_NO_REGS,
            qemu_plugin_cond::QEMU_PLUGIN_COND_GE,
            s.gate,
            GATE,
            n as *mut c_void,
        );
        for i in 0..n {
            let insn = qemu_plugin_tb_get_insn(tb, i);
            qemu_plugin_register_vcpu_insn_exec_inline_per_vcpu(
                insn,
                qemu_plugin_op::QEMU_PLUGIN_INLINE_ADD_U64,
                s.icount,
                1,
            );
            qemu_plugin_register_vcpu_mem_cb(
                insn,
                Some(on_store),
                qemu_plugin_cb_flags::QEMU_PLUGIN_CB_NO_REGS,
                qemu_plugin_mem_rw::QEMU_PLUGIN_MEM_W,
                std::ptr::null_mut(),
            );
            let mut bytes = [0u8; 4];
            let size = qemu_plugin_insn_size(insn).min(4);
            let got = qemu_plugin_insn_data(insn, bytes.as_mut_ptr().cast(), size);
            if is_wfi(&bytes[..got.min(size)]) {
                qemu_plugin_register_vcpu_insn_exec_cb(
                    insn,
                    Some(on_wfi),
                    qemu_plugin_cb_flags::QEMU_PLUGIN_CB_NO_REGS,
                    std::ptr::null_mut(),
                );
            }
        }
    }
}

unsafe extern "C" fn on_exit(_id: qemu_plugin_id_t, _udata: *mut c_void) {
    if let Some(s) = STATE.get() {
        // The vCPU may hold the port while parked; never block QEMU's exit on it.
        if let Ok(port) = s.port.try_lock() {
            port.exit();
        }
    }
}

fn args(argc: c_int, argv: *mut *mut c_char) -> Vec<(String, String)> {
    (0..argc as usize)
        .filter_map(|i| {
            // SAFETY: QEMU passes argc valid C strings.
            let arg = unsafe { CStr::from_ptr(*argv.add(i)) }.to_string_lossy();
            let (k, v) = arg.split_once('=')?;
            Some((k.to_string(), v.to_string()))
        })
        .collect()
}

/// QEMU's entry point.
#[no_mangle]
pub unsafe extern "C" fn qemu_plugin_install(
    id: qemu_plugin_id_t,
    info: *const qemu_info_t,
    argc: c_int,
    argv: *mut *mut c_char,
) -> c_int {
    let args = args(argc, argv);
    let Some(path) = args
        .iter()
        .find(|(k, _)| k == "shm")
        .map(|(_, v)| v.clone())
    else {
        out("missing argument shm=PATH (the rig passes the region of this node)");
        return -1;
    };
    // SAFETY: QEMU passes a valid info block.
    let info = unsafe { &*info };
    if info.system_emulation && unsafe { info.__bindgen_anon_1.system.max_vcpus } > 1 {
        out("one vCPU only (an lm3s6965 board has one core)");
        return -1;
    }
    let region = match Region::open(&path) {
        Ok(r) => r,
        Err(e) => {
            out(&e.to_string());
            return -1;
        }
    };
    // SAFETY: scoreboards of one u64 per vCPU, alive until QEMU exits.
    let (icount, gate) = unsafe {
        let a = qemu_plugin_scoreboard_new(8);
        let b = qemu_plugin_scoreboard_new(8);
        (
            qemu_plugin_u64 {
                score: a,
                offset: 0,
            },
            qemu_plugin_u64 {
                score: b,
                offset: 0,
            },
        )
    };
    let port = PluginPort::new(region, info.version.cur as u32);
    let sleep = match internals::Qemu::find() {
        Ok(q) => Some(sleep::Sleep::new(Box::leak(Box::new(q)))),
        Err(missing) => {
            out(&format!(
                "this QEMU does not export {missing}: boards idle by polling (no exact sleep)"
            ));
            None
        }
    };
    port.set_sleep_capable(sleep.is_some());
    let state = State {
        port: std::sync::Mutex::new(port),
        icount,
        gate,
        horizon_ns: std::sync::atomic::AtomicU64::new(0),
        released: std::sync::atomic::AtomicBool::new(false),
        sleep,
    };
    if STATE.set(state).is_err() {
        out("loaded twice");
        return -1;
    }
    // Arm the gate so that the first block parks at time 0 until the rig's first grant.
    // (The scoreboard starts at zero; GATE - 1 makes the first block entry fire.)
    // The vCPU does not exist yet: set it from the vCPU init callback.
    unsafe {
        qemu_plugin_register_vcpu_init_cb(id, Some(on_vcpu_init));
        qemu_plugin_register_vcpu_tb_trans_cb(id, Some(on_tb_trans));
        qemu_plugin_register_atexit_cb(id, Some(on_exit), std::ptr::null_mut());
    }
    0
}

unsafe extern "C" fn on_vcpu_init(_id: qemu_plugin_id_t, vcpu: c_uint) {
    // SAFETY: valid scoreboard entry for this vCPU.
    unsafe { qemu_plugin_u64_set(state().gate, vcpu, GATE - 1) };
}
