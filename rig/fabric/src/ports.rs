//! The fabric handle and its typed publishers and subscribers.

use std::time::{Duration, Instant};

use iceoryx2::port::update_connections::UpdateConnections;
use iceoryx2::prelude::*;
use iceoryx2::service::port_factory::publish_subscribe::PortFactory as PsFactory;

use crate::error::{ipc, FabricError};
use crate::names::{RunName, Topic};
use crate::payload::Payload;

type IpcPublisher<T> = iceoryx2::port::publisher::Publisher<ipc::Service, T, ()>;
type IpcSubscriber<T> = iceoryx2::port::subscriber::Subscriber<ipc::Service, T, ()>;

/// Most publishers / subscribers / nodes on one service.
const MAX_PUBLISHERS: usize = 8;
const MAX_SUBSCRIBERS: usize = 16;
const MAX_NODES: usize = 32;

/// One process's (or component's) attachment to a run's services: an iceoryx2 node.
///
/// Dropping it (also while unwinding from a panic) releases the node; every port holds what it
/// needs, so ports may outlive the `Fabric` value that made them. On creation, resources left by
/// dead processes (crashed runs) are cleaned up.
///
/// The handle is not `Send` (iceoryx2 `ipc::Service` ports are single-threaded): create one per
/// thread that needs ports.
pub struct Fabric {
    node: Node<ipc::Service>,
    run: RunName,
}

impl std::fmt::Debug for Fabric {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Fabric")
            .field("run", &self.run)
            .finish_non_exhaustive()
    }
}

pub(crate) fn make_node(name: &str) -> Result<Node<ipc::Service>, FabricError> {
    static LOG_LEVEL: std::sync::Once = std::sync::Once::new();
    // iceoryx2 logs to the console; keep it to errors unless IOX2_LOG_LEVEL says otherwise.
    LOG_LEVEL.call_once(|| set_log_level_from_env_or(LogLevel::Error));
    let node_name = NodeName::new(name).map_err(ipc("name the node", name))?;
    let node = NodeBuilder::new()
        .name(&node_name)
        .create::<ipc::Service>()
        .map_err(ipc("create the node", name))?;
    let state = node.try_cleanup_dead_nodes();
    if state.cleanups > 0 || state.failed_cleanups > 0 {
        tracing::info!(
            cleaned = state.cleanups,
            failed = state.failed_cleanups,
            "cleaned up iceoryx2 resources of dead processes"
        );
    }
    Ok(node)
}

impl Fabric {
    /// Attaches to run `run` as component `component` (a label for diagnostics, e.g. `"hub"`,
    /// `"tap"`). Cleans up dead nodes' resources first.
    pub fn open(run: &RunName, component: &str) -> Result<Self, FabricError> {
        let node = make_node(&format!("rig/{run}/{component}"))?;
        Ok(Self {
            node,
            run: run.clone(),
        })
    }

    /// The run.
    pub fn run(&self) -> &RunName {
        &self.run
    }

    /// Whether SIGINT/SIGTERM was received (iceoryx2 catches them so ports are dropped cleanly;
    /// long-running loops must check this and return).
    pub fn termination_requested(&self) -> bool {
        self.node.wait(Duration::ZERO).is_err()
    }

    pub(crate) fn node(&self) -> &Node<ipc::Service> {
        &self.node
    }

    fn service<T: Payload>(
        &self,
        topic: &Topic,
    ) -> Result<(PsFactory<ipc::Service, T, ()>, String), FabricError> {
        let sname = topic.service_name(&self.run);
        let name = ServiceName::new(&sname).map_err(ipc("build the service name", &sname))?;
        // The run service is created only by `announce_run` (it carries the run's attributes).
        let svc = if *topic == Topic::Run {
            pubsub_builder::<T>(&self.node, &name)
                .open()
                .map_err(ipc("open the run service (is the run announced?)", &sname))?
        } else {
            pubsub_builder::<T>(&self.node, &name)
                .open_or_create()
                .map_err(ipc("open or create the service", &sname))?
        };
        Ok((svc, sname))
    }

    /// A publisher of `T` on `topic`.
    pub fn publisher<T: Payload>(&self, topic: &Topic) -> Result<Publisher<T>, FabricError> {
        let (svc, sname) = self.service::<T>(topic)?;
        Publisher::from_parts(svc, sname)
    }

    /// A subscriber of `T` on `topic`. Samples sent before it exists are missed, except the
    /// last [`Payload::HISTORY`] ones; use [`Publisher::wait_for_subscribers`] as a handshake.
    /// On [`Topic::Run`] the run must have been announced ([`Fabric::announce_run`]).
    pub fn subscriber<T: Payload>(&self, topic: &Topic) -> Result<Subscriber<T>, FabricError> {
        let (svc, sname) = self.service::<T>(topic)?;
        let inner = svc
            .subscriber_builder()
            .create()
            .map_err(ipc("create a subscriber", &sname))?;
        Ok(Subscriber {
            inner,
            _service: svc,
            name: sname,
            policy: WaitPolicy::default(),
        })
    }
}

pub(crate) fn pubsub_builder<'a, T: Payload>(
    node: &'a Node<ipc::Service>,
    name: &'a ServiceName,
) -> iceoryx2::service::builder::publish_subscribe::Builder<T, (), ipc::Service> {
    node.service_builder(name)
        .publish_subscribe::<T>()
        .max_publishers(MAX_PUBLISHERS)
        .max_subscribers(MAX_SUBSCRIBERS)
        .max_nodes(MAX_NODES)
        .subscriber_max_buffer_size(T::BUFFER)
        .history_size(T::HISTORY)
        .enable_safe_overflow(true)
}

/// A typed publisher. Sending never blocks: a subscriber whose buffer is full loses its oldest
/// sample (safe overflow).
pub struct Publisher<T: Payload> {
    inner: IpcPublisher<T>,
    service: PsFactory<ipc::Service, T, ()>,
    name: String,
}

impl<T: Payload> Publisher<T> {
    pub(crate) fn from_parts(
        svc: PsFactory<ipc::Service, T, ()>,
        name: String,
    ) -> Result<Self, FabricError> {
        let inner = svc
            .publisher_builder()
            .create()
            .map_err(ipc("create a publisher", &name))?;
        Ok(Publisher {
            inner,
            service: svc,
            name,
        })
    }

    /// Sends a copy of `value`; returns how many subscribers it reached.
    pub fn send(&self, value: T) -> Result<usize, FabricError> {
        self.inner
            .send_copy(value)
            .map_err(ipc("send a sample", &self.name))
    }

    /// Connects subscribers that appeared since the last send (delivering history to them).
    pub fn refresh(&self) -> Result<(), FabricError> {
        self.inner
            .update_connections()
            .map_err(ipc("update connections", &self.name))
    }

    /// Subscribers currently on the service.
    pub fn subscriber_count(&self) -> usize {
        self.service.dynamic_config().number_of_subscribers()
    }

    /// Handshake: waits (sleeping 100 µs steps) until at least `n` subscribers exist.
    pub fn wait_for_subscribers(&self, n: usize, timeout: Duration) -> Result<(), FabricError> {
        let start = Instant::now();
        while self.subscriber_count() < n {
            if start.elapsed() >= timeout {
                return Err(FabricError::Timeout {
                    what: format!("{n} subscriber(s)"),
                    service: self.name.clone(),
                    waited: timeout,
                });
            }
            std::thread::sleep(Duration::from_micros(100));
        }
        self.refresh()
    }

    /// Full service name.
    pub fn service_name(&self) -> &str {
        &self.name
    }
}

/// How [`Subscriber::recv_timeout`] waits: spin, then yield, then sleep with exponential
/// backoff. See the crate docs for why the fabric polls rather than blocks on events.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct WaitPolicy {
    /// Busy-poll this long first (lowest latency, burns the core).
    pub spin: Duration,
    /// Then poll with `yield_now` until this much time has passed since the wait began.
    pub yield_until: Duration,
    /// Then sleep between polls, starting at 20 µs and doubling up to this.
    pub max_sleep: Duration,
}

impl WaitPolicy {
    /// For tight loops (plant, emulated boards): spin 200 µs, yield to 2 ms, sleep ≤ 200 µs.
    pub const LOW_LATENCY: WaitPolicy = WaitPolicy {
        spin: Duration::from_micros(200),
        yield_until: Duration::from_millis(2),
        max_sleep: Duration::from_micros(200),
    };
    /// For observers (tap, recorder in another process): no spinning, sleeps ≤ 5 ms.
    pub const RELAXED: WaitPolicy = WaitPolicy {
        spin: Duration::ZERO,
        yield_until: Duration::ZERO,
        max_sleep: Duration::from_millis(5),
    };
    /// Pure busy-poll (benchmarks; needs a core of its own to be worth it).
    pub const SPIN: WaitPolicy = WaitPolicy {
        spin: Duration::MAX,
        yield_until: Duration::MAX,
        max_sleep: Duration::ZERO,
    };
}

impl Default for WaitPolicy {
    /// Spin 20 µs, yield up to 500 µs, then sleep ≤ 1 ms.
    fn default() -> Self {
        WaitPolicy {
            spin: Duration::from_micros(20),
            yield_until: Duration::from_micros(500),
            max_sleep: Duration::from_millis(1),
        }
    }
}

/// A typed subscriber.
pub struct Subscriber<T: Payload> {
    inner: IpcSubscriber<T>,
    _service: PsFactory<ipc::Service, T, ()>,
    name: String,
    policy: WaitPolicy,
}

impl<T: Payload> Subscriber<T> {
    /// Sets the wait policy of [`recv_timeout`](Self::recv_timeout) (builder style).
    pub fn with_policy(mut self, policy: WaitPolicy) -> Self {
        self.policy = policy;
        self
    }

    /// The next sample, if one is there (never blocks).
    pub fn try_recv(&self) -> Result<Option<T>, FabricError> {
        match self.inner.receive() {
            Ok(Some(sample)) => Ok(Some(*sample)),
            Ok(None) => Ok(None),
            Err(e) => Err(ipc("receive a sample", &self.name)(e)),
        }
    }

    /// Appends every waiting sample to `out`; returns how many.
    pub fn drain_into(&self, out: &mut Vec<T>) -> Result<usize, FabricError> {
        let mut n = 0;
        while let Some(v) = self.try_recv()? {
            out.push(v);
            n += 1;
        }
        Ok(n)
    }

    /// The next sample, waiting up to `timeout` according to the [`WaitPolicy`].
    pub fn recv_timeout(&self, timeout: Duration) -> Result<Option<T>, FabricError> {
        let start = Instant::now();
        let mut sleep = Duration::from_micros(20);
        loop {
            if let Some(v) = self.try_recv()? {
                return Ok(Some(v));
            }
            let elapsed = start.elapsed();
            if elapsed >= timeout {
                return Ok(None);
            }
            if elapsed < self.policy.spin {
                std::hint::spin_loop();
            } else if elapsed < self.policy.yield_until {
                std::thread::yield_now();
            } else {
                let left = timeout - elapsed;
                std::thread::sleep(
                    sleep
                        .min(left)
                        .min(self.policy.max_sleep.max(Duration::from_micros(1))),
                );
                sleep = (sleep * 2).min(self.policy.max_sleep.max(Duration::from_micros(20)));
            }
        }
    }

    /// Full service name.
    pub fn service_name(&self) -> &str {
        &self.name
    }
}
