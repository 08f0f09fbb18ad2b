//! The medium: scheduling, collisions, delivery, and the run loop.

use std::sync::atomic::{AtomicBool, Ordering};

use crate::clock::{Clock, MonotonicClock};
use crate::node::{BusNode, NodeError, NodeOptions, RxChar};
use crate::wait::Waiter;
use crate::wire::{FrameFormat, NodeEvent, NodeEventKind, NodeId, WireEvent, WireFlags, WireSink};

/// Hub configuration.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct HubConfig {
    /// Baud rate (bits per second), e.g. 1_000_000.
    pub baud: u32,
    /// Character format (default 8N1, 10 bits).
    pub format: FrameFormat,
    /// Real-time mode: how long before a deadline the hub stops sleeping (timerfd) and spins
    /// (checking the node fds with a zero-timeout epoll). Larger = more precise delivery on a
    /// loaded machine, more CPU. Default 20 µs.
    pub spin_ns: u64,
    /// Real-time mode: the longest the hub sleeps without looking at its stop flag. Default 5 ms.
    pub idle_wait_ns: u64,
    /// A point-to-point UART (its own TX and RX wires) rather than the half-duplex bus: two
    /// senders never collide. For a link with two nodes, each the other's receiver (a QEMU
    /// board's I/O link). Default `false`.
    pub full_duplex: bool,
}

impl HubConfig {
    /// 8N1 at `baud` with default wait tuning.
    pub fn new(baud: u32) -> Self {
        Self {
            baud,
            format: FrameFormat::N81,
            spin_ns: 20_000,
            idle_wait_ns: 5_000_000,
            full_duplex: false,
        }
    }

    /// A point-to-point full-duplex UART at `baud` (see [`HubConfig::full_duplex`]).
    pub fn full_duplex(baud: u32) -> Self {
        Self {
            full_duplex: true,
            ..Self::new(baud)
        }
    }
}

impl Default for HubConfig {
    /// 1 Mbaud 8N1.
    fn default() -> Self {
        Self::new(1_000_000)
    }
}

/// Errors of the hub itself (node failures are node events, not errors).
#[derive(Debug, thiserror::Error)]
pub enum HubError {
    /// The configuration cannot work.
    #[error("invalid hub configuration: {0}")]
    Config(String),
    /// An OS facility of the real-time wait (epoll, timerfd) failed.
    #[error("bus hub cannot {action}: {source}")]
    Os {
        /// What the hub was doing.
        action: &'static str,
        /// The OS error.
        #[source]
        source: nix::Error,
    },
}

/// Counters of one node.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct NodeStats {
    /// The node's name.
    pub name: String,
    /// Characters the node drove.
    pub tx_chars: u64,
    /// Characters delivered to the node.
    pub rx_chars: u64,
    /// Characters the node drove that collided.
    pub collided_chars: u64,
    /// Whether the node is still on the bus.
    pub connected: bool,
}

/// Counters of the hub.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct HubStats {
    /// Per node, indexed by [`NodeId`].
    pub nodes: Vec<NodeStats>,
    /// Collisions: pairs of characters from different nodes that overlapped in wire time.
    pub collisions: u64,
    /// Characters whose wire time ended (reported to the sink).
    pub wire_chars: u64,
}

/// What one [`Hub::step`] did.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct StepReport {
    /// Run time of the step.
    pub now_ns: u64,
    /// Characters newly put on the wire.
    pub scheduled: usize,
    /// Characters whose wire time ended and that were delivered.
    pub delivered: usize,
    /// The next time the hub has something to do (a wire end, a node wake-up), if any.
    pub next_deadline_ns: Option<u64>,
}

/// Why [`Hub::run_until`] returned.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RunEnd {
    /// The stop flag was set.
    Stopped,
    /// The run time limit was reached.
    Deadline,
    /// Every node has left the bus.
    AllNodesGone,
    /// Virtual time only: nothing is scheduled and no node has an fd, nothing can happen.
    Idle,
}

struct Slot {
    node: Box<dyn BusNode>,
    opts: NodeOptions,
    connected: bool,
    /// Start of the current back-to-back burst and index of the next character in it: character
    /// k starts at `burst_start + k * char_time`, computed exactly (no accumulated rounding).
    burst_start_ns: u64,
    burst_len: u64,
    /// Wire end of the last character scheduled.
    tx_free_ns: u64,
    stats: NodeStats,
}

#[derive(Debug, Clone, Copy)]
struct OnWire {
    node: NodeId,
    byte: u8,
    /// AND of the bytes of every character it overlapped with (0xFF if none).
    mask: u8,
    start_ns: u64,
    end_ns: u64,
    flags: WireFlags,
}

/// The half-duplex multi-drop medium. See the crate docs for the model.
pub struct Hub {
    cfg: HubConfig,
    clock: Box<dyn Clock>,
    slots: Vec<Slot>,
    /// Characters whose wire time has not ended yet.
    on_wire: Vec<OnWire>,
    collisions: u64,
    wire_chars: u64,
    scratch: Vec<u8>,
    due: Vec<OnWire>,
}

impl Hub {
    /// A hub on the real monotonic clock (zero = now).
    pub fn new(cfg: HubConfig) -> Result<Self, HubError> {
        Self::with_clock(cfg, Box::new(MonotonicClock::new()))
    }

    /// A hub on any clock (a [`ManualClock`](crate::ManualClock) for tests and virtual time).
    pub fn with_clock(cfg: HubConfig, clock: Box<dyn Clock>) -> Result<Self, HubError> {
        if cfg.baud == 0 {
            return Err(HubError::Config("baud rate must be > 0".into()));
        }
        if !(5..=9).contains(&cfg.format.data_bits) || !(1..=2).contains(&cfg.format.stop_bits) {
            return Err(HubError::Config(format!(
                "unsupported character format {:?} (data bits 5..=9, stop bits 1..=2)",
                cfg.format
            )));
        }
        Ok(Self {
            cfg,
            clock,
            slots: Vec::new(),
            on_wire: Vec::new(),
            collisions: 0,
            wire_chars: 0,
            scratch: Vec::with_capacity(4096),
            due: Vec::new(),
        })
    }

    /// The configuration.
    pub fn config(&self) -> &HubConfig {
        &self.cfg
    }

    /// Current run time.
    pub fn now_ns(&self) -> u64 {
        self.clock.now_ns()
    }

    /// Wire time of `n` back-to-back characters, in ns (rounded down).
    pub fn chars_time_ns(&self, n: u64) -> u64 {
        let bits = u128::from(self.cfg.format.bits_per_char()) * u128::from(n);
        (bits * 1_000_000_000 / u128::from(self.cfg.baud)) as u64
    }

    /// Adds a node with default options (no local echo).
    pub fn add_node(&mut self, node: Box<dyn BusNode>) -> NodeId {
        self.add_node_with(node, NodeOptions::default())
    }

    /// Adds a node with options.
    ///
    /// # Panics
    /// If more than 65 535 nodes are added.
    pub fn add_node_with(&mut self, node: Box<dyn BusNode>, opts: NodeOptions) -> NodeId {
        let id = NodeId(u16::try_from(self.slots.len()).expect("at most 65535 bus nodes"));
        let stats = NodeStats {
            name: node.name().to_string(),
            connected: true,
            ..NodeStats::default()
        };
        self.slots.push(Slot {
            node,
            opts,
            connected: true,
            burst_start_ns: 0,
            burst_len: 0,
            tx_free_ns: 0,
            stats,
        });
        id
    }

    /// Node names, indexed by [`NodeId`].
    pub fn node_names(&self) -> Vec<String> {
        self.slots.iter().map(|s| s.stats.name.clone()).collect()
    }

    /// Number of nodes added.
    pub fn node_count(&self) -> usize {
        self.slots.len()
    }

    /// Whether node `id` is still on the bus.
    pub fn is_connected(&self, id: NodeId) -> bool {
        self.slots
            .get(usize::from(id.0))
            .is_some_and(|s| s.connected)
    }

    /// The fds of the connected nodes that have one (to wait on from outside the hub).
    pub fn node_fds(&self) -> Vec<std::os::fd::RawFd> {
        self.slots
            .iter()
            .filter(|s| s.connected)
            .filter_map(|s| s.node.raw_fd())
            .collect()
    }

    /// Counters.
    pub fn stats(&self) -> HubStats {
        HubStats {
            nodes: self.slots.iter().map(|s| s.stats.clone()).collect(),
            collisions: self.collisions,
            wire_chars: self.wire_chars,
        }
    }

    /// One deterministic step at the clock's current time: collect what every node drives,
    /// put it on the wire, and deliver (and report) every character whose wire time has ended.
    /// Repeats collection after deliveries so that a node answering instantly is seen in the
    /// same step (its answer still starts no earlier than now).
    pub fn step(&mut self, sink: &mut dyn WireSink) -> StepReport {
        let now = self.clock.now_ns();
        let mut report = StepReport {
            now_ns: now,
            ..StepReport::default()
        };
        loop {
            report.scheduled += self.collect(now, sink);
            let delivered = self.deliver_due(now, sink);
            report.delivered += delivered;
            if delivered == 0 {
                break;
            }
        }
        report.next_deadline_ns = self.next_deadline_ns();
        report
    }

    /// The next time something is due: the earliest wire end or node wake-up.
    pub fn next_deadline_ns(&self) -> Option<u64> {
        let wire = self.on_wire.iter().map(|c| c.end_ns).min();
        let nodes = self
            .slots
            .iter()
            .filter(|s| s.connected)
            .filter_map(|s| s.node.next_wakeup_ns())
            .min();
        match (wire, nodes) {
            (Some(a), Some(b)) => Some(a.min(b)),
            (a, b) => a.or(b),
        }
    }

    /// Runs until `stop` is set, run time reaches `until_ns` (if given), or every node is gone.
    ///
    /// On a real clock the hub sleeps in epoll on the node fds and a timerfd armed for the next
    /// deadline (timer slack 1 ns), and spins for the last [`HubConfig::spin_ns`]. On a virtual
    /// clock it jumps from deadline to deadline without sleeping.
    pub fn run_until(
        &mut self,
        stop: &AtomicBool,
        until_ns: Option<u64>,
        sink: &mut dyn WireSink,
    ) -> Result<RunEnd, HubError> {
        let mut waiter =
            if self.clock.is_virtual() && self.slots.iter().all(|s| s.node.raw_fd().is_none()) {
                None
            } else {
                let mut w = Waiter::new()?;
                for (i, s) in self.slots.iter().enumerate() {
                    if let (true, Some(fd)) = (s.connected, s.node.raw_fd()) {
                        w.register(fd, i as u64)?;
                    }
                }
                Some(w)
            };
        loop {
            if stop.load(Ordering::Relaxed) {
                return Ok(RunEnd::Stopped);
            }
            if !self.slots.is_empty()
                && self.slots.iter().all(|s| !s.connected)
                && self.on_wire.is_empty()
            {
                return Ok(RunEnd::AllNodesGone);
            }
            let report = self.step(sink);
            if let Some(w) = waiter.as_mut() {
                for s in self.slots.iter().filter(|s| !s.connected) {
                    if let Some(fd) = s.node.raw_fd() {
                        w.deregister(fd);
                    }
                }
            }
            if until_ns.is_some_and(|u| report.now_ns >= u) {
                return Ok(RunEnd::Deadline);
            }
            let target = match (report.next_deadline_ns, until_ns) {
                (Some(d), Some(u)) => Some(d.min(u)),
                (d, u) => d.or(u),
            };
            if self.clock.is_virtual() {
                match (target, waiter.as_mut()) {
                    (Some(t), _) => {
                        // A wake-up that produced nothing must not stall virtual time.
                        let idle = report.scheduled == 0 && report.delivered == 0;
                        let floor = if idle {
                            report.now_ns + 1
                        } else {
                            report.now_ns
                        };
                        self.clock.advance_to(t.max(floor));
                    }
                    (None, None) => return Ok(RunEnd::Idle),
                    (None, Some(w)) => w.wait_real(&*self.clock, None, &self.cfg)?,
                }
            } else if let Some(w) = waiter.as_mut() {
                w.wait_real(&*self.clock, target, &self.cfg)?;
            }
        }
    }

    fn collect(&mut self, now: u64, sink: &mut dyn WireSink) -> usize {
        let mut scheduled = 0;
        for i in 0..self.slots.len() {
            if !self.slots[i].connected {
                continue;
            }
            self.scratch.clear();
            let res = self.slots[i].node.poll_tx(now, &mut self.scratch);
            // Bytes read before an error (e.g. data then EOF) still go on the wire.
            let bytes = std::mem::take(&mut self.scratch);
            for &b in &bytes {
                self.schedule(i, b, now);
                scheduled += 1;
            }
            self.scratch = bytes;
            if let Err(e) = res {
                self.drop_node(i, now, e, sink);
            }
        }
        scheduled
    }

    fn schedule(&mut self, i: usize, byte: u8, now: u64) {
        let (burst_start, k) = {
            let slot = &mut self.slots[i];
            if now >= slot.tx_free_ns || slot.burst_len == 0 {
                slot.burst_start_ns = now.max(slot.tx_free_ns);
                slot.burst_len = 0;
            }
            let k = slot.burst_len;
            slot.burst_len += 1;
            (slot.burst_start_ns, k)
        };
        let start = burst_start + self.chars_time_ns(k);
        let end = burst_start + self.chars_time_ns(k + 1);
        self.slots[i].tx_free_ns = end;
        self.slots[i].stats.tx_chars += 1;
        let node = NodeId(i as u16);
        let mut ch = OnWire {
            node,
            byte,
            mask: 0xFF,
            start_ns: start,
            end_ns: end,
            flags: WireFlags::NONE,
        };
        for other in self.on_wire.iter_mut().filter(|_| !self.cfg.full_duplex) {
            if other.node != node && other.start_ns < end && start < other.end_ns {
                other.mask &= byte;
                other.flags.insert(WireFlags::COLLIDED);
                ch.mask &= other.byte;
                ch.flags.insert(WireFlags::COLLIDED);
                self.collisions += 1;
                tracing::debug!(a = %other.node, b = %node, t_ns = start, "bus collision");
            }
        }
        self.on_wire.push(ch);
    }

    fn deliver_due(&mut self, now: u64, sink: &mut dyn WireSink) -> usize {
        self.due.clear();
        let mut k = 0;
        while k < self.on_wire.len() {
            if self.on_wire[k].end_ns <= now {
                self.due.push(self.on_wire.swap_remove(k));
            } else {
                k += 1;
            }
        }
        self.due.sort_by_key(|c| (c.end_ns, c.start_ns, c.node));
        let due = std::mem::take(&mut self.due);
        for c in &due {
            let line = c.byte & c.mask;
            let src = usize::from(c.node.0);
            let mut flags = c.flags;
            if !self.slots[src].connected {
                flags.insert(WireFlags::SENDER_GONE);
            }
            if flags.collided() {
                self.slots[src].stats.collided_chars += 1;
            }
            self.wire_chars += 1;
            sink.on_wire(&WireEvent {
                node: c.node,
                byte: c.byte,
                line,
                start_ns: c.start_ns,
                end_ns: c.end_ns,
                flags,
            });
            let rx = RxChar {
                byte: line,
                start_ns: c.start_ns,
                end_ns: c.end_ns,
                flags,
                // Bytes of one sender are scheduled back to back, so anything it has
                // scheduled past this character's end continues the burst.
                more_follows: self.slots[src].tx_free_ns > c.end_ns,
            };
            for j in 0..self.slots.len() {
                let slot = &mut self.slots[j];
                if !slot.connected || (j == src && !slot.opts.local_echo) {
                    continue;
                }
                match slot.node.deliver(rx, now) {
                    Ok(()) => slot.stats.rx_chars += 1,
                    Err(e) => self.drop_node(j, now, e, sink),
                }
            }
        }
        let n = due.len();
        self.due = due;
        n
    }

    fn drop_node(&mut self, i: usize, now: u64, e: NodeError, sink: &mut dyn WireSink) {
        let slot = &mut self.slots[i];
        if !slot.connected {
            return;
        }
        slot.connected = false;
        slot.stats.connected = false;
        tracing::warn!(node = %slot.stats.name, error = %e, "bus node left the bus");
        sink.on_node_event(&NodeEvent {
            node: NodeId(i as u16),
            at_ns: now,
            kind: NodeEventKind::Disconnected {
                reason: e.to_string(),
            },
        });
    }
}
