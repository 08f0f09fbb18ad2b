//! The plugin's side of one node's barrier (runs on QEMU's vCPU thread).
use std::sync::atomic::Ordering;

use crate::layout::{state, TxEntry, TX_RING};
use crate::region::Region;
use crate::spin;

/// A grant the vCPU received.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Grant {
    /// Run until guest time reaches this (ns).
    pub horizon_ns: u64,
    /// UARTs to synchronise with before resuming (bit per UART).
    pub sync_mask: u32,
}

/// What the plugin drives of its node's region.
#[derive(Debug)]
pub struct PluginPort {
    region: Region,
    seen_seq: u64,
    released: bool,
}

impl PluginPort {
    /// Wraps a region opened with [`Region::open`] and marks the plugin attached.
    pub fn new(region: Region, api_version: u32) -> PluginPort {
        let p = &region.shm().plugin;
        p.api_version.store(api_version, Ordering::Relaxed);
        p.state.store(state::RUNNING, Ordering::Release);
        PluginPort {
            region,
            seen_seq: 0,
            released: false,
        }
    }

    /// The UARTs whose flag register the rig wants at every park.
    pub fn watched(&self) -> u32 {
        self.region.shm().rig.watch_mask.load(Ordering::Relaxed)
    }

    /// Publishes UART `uart`'s flag register (call before [`park`](Self::park)).
    pub fn publish_flags(&self, uart: usize, fr: u32) {
        self.region.shm().plugin.fr[uart].store(fr, Ordering::Release);
    }

    /// Parks at guest time `now_ns` and waits for the next grant. `None` once the rig has
    /// released the node (run freely from then on).
    pub fn park(&mut self, now_ns: u64) -> Option<Grant> {
        self.park_as(now_ns, None)
    }

    /// Parks asleep (the vCPU is halted in `wfi`) at `now_ns`; it wakes on its own at
    /// `wake_ns` (`u64::MAX`: never) unless the rig delivers something before.
    pub fn park_asleep(&mut self, now_ns: u64, wake_ns: u64) -> Option<Grant> {
        self.park_as(now_ns, Some(wake_ns))
    }

    fn park_as(&mut self, now_ns: u64, asleep: Option<u64>) -> Option<Grant> {
        if self.released {
            return None;
        }
        let shm = self.region.shm();
        shm.plugin.now_ns.store(now_ns, Ordering::Relaxed);
        shm.plugin
            .wake_ns
            .store(asleep.unwrap_or(u64::MAX), Ordering::Relaxed);
        shm.plugin
            .asleep
            .store(u32::from(asleep.is_some()), Ordering::Relaxed);
        shm.plugin
            .parked_seq
            .store(self.seen_seq, Ordering::Relaxed);
        shm.plugin.state.store(state::PARKED, Ordering::Release);
        spin::Futex {
            word: &shm.plugin.park_word,
            sleeping: &shm.rig.rig_sleeping,
        }
        .wake();
        let seen = self.seen_seq;
        let waited = spin::wait_or_sleep(
            || {
                shm.rig.grant_seq.load(Ordering::Acquire) != seen
                    || shm.rig.release.load(Ordering::Acquire) != 0
            },
            |_| true,
            spin::Futex {
                word: &shm.rig.grant_word,
                sleeping: &shm.plugin.plugin_sleeping,
            },
            spin::sleep_after(&shm.rig.sleep_after_ns),
        );
        if let Ok((yields, slept)) = waited {
            if yields > 0 {
                shm.plugin.yields.fetch_add(1, Ordering::Relaxed);
            }
            if slept {
                shm.plugin.sleeps.fetch_add(1, Ordering::Relaxed);
            }
        }
        shm.plugin.state.store(state::RUNNING, Ordering::Release);
        if shm.rig.release.load(Ordering::Acquire) != 0 {
            self.released = true;
            return None;
        }
        self.seen_seq = shm.rig.grant_seq.load(Ordering::Acquire);
        Some(Grant {
            horizon_ns: shm.rig.horizon_ns.load(Ordering::Relaxed),
            sync_mask: shm.rig.sync_mask.load(Ordering::Relaxed),
        })
    }

    /// The bytes the rig staged for UART `uart` with the last grant (parked asleep).
    pub fn staged_rx(&self, uart: usize) -> Staged {
        let rig = &self.region.shm().rig;
        let len = (rig.rx_len[uart].load(Ordering::Relaxed) as usize).min(crate::layout::RX_DIRECT);
        let mut out = [0u8; crate::layout::RX_DIRECT];
        for (w, word) in rig.rx[uart].iter().enumerate() {
            out[w * 8..w * 8 + 8].copy_from_slice(&word.load(Ordering::Relaxed).to_le_bytes());
        }
        Staged { buf: out, len }
    }

    /// Records a byte UART `uart` transmitted at guest time `t_ns`.
    pub fn push_tx(&self, t_ns: u64, uart: u32, byte: u8) {
        let shm = self.region.shm();
        let head = shm.plugin.tx_head.load(Ordering::Relaxed);
        let tail = shm.rig.tx_tail.load(Ordering::Acquire);
        if head - tail >= TX_RING as u64 {
            shm.plugin.tx_dropped.fetch_add(1, Ordering::Relaxed);
            return;
        }
        let slot = (head % TX_RING as u64) as usize;
        // SAFETY: the slot lies between tail and head + 1, which the rig does not read until
        // the Release store of the new head below; only this thread writes slots.
        unsafe {
            let p = std::ptr::addr_of!(shm.tx[slot]) as *mut TxEntry;
            p.write_volatile(TxEntry {
                t_ns,
                uart,
                byte: u32::from(byte),
            });
        }
        shm.plugin.tx_head.store(head + 1, Ordering::Release);
    }

    /// Says whether the plugin can keep the clock across a `wfi` (see the layout's
    /// `sleep_capable`).
    pub fn set_sleep_capable(&self, capable: bool) {
        self.region
            .shm()
            .plugin
            .sleep_capable
            .store(u32::from(capable), Ordering::Release);
    }

    /// Counts a sleep that ended after `slept_ns` of guest time.
    pub fn count_nap(&self, slept_ns: u64) {
        let p = &self.region.shm().plugin;
        p.naps.fetch_add(1, Ordering::Relaxed);
        p.slept_ns.fetch_add(slept_ns, Ordering::Relaxed);
    }

    /// Counts a timing fault (QEMU's clock and the plugin's apart after a sleep, or a UART
    /// without room for staged bytes).
    pub fn count_slip(&self) {
        self.region
            .shm()
            .plugin
            .clock_slips
            .fetch_add(1, Ordering::Relaxed);
    }

    /// Counts one `wfi`.
    pub fn count_wfi(&self) {
        self.region
            .shm()
            .plugin
            .wfi_count
            .fetch_add(1, Ordering::Relaxed);
    }

    /// Marks the node exited (QEMU's atexit).
    pub fn exit(&self) {
        self.region
            .shm()
            .plugin
            .state
            .store(state::EXITED, Ordering::Release);
    }
}

/// Bytes the rig staged for a UART: up to [`RX_DIRECT`](crate::layout::RX_DIRECT).
#[derive(Debug, Clone, Copy)]
pub struct Staged {
    buf: [u8; crate::layout::RX_DIRECT],
    len: usize,
}

impl std::ops::Deref for Staged {
    type Target = [u8];
    fn deref(&self) -> &[u8] {
        &self.buf[..self.len]
    }
}
