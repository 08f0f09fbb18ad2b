//! The hub-side wire publisher.

use bus_hub::{NodeEvent, WireEvent, WireSink};

use crate::error::FabricError;
use crate::names::Topic;
use crate::payload::{WireSample, WIRE_KIND_NODE_GONE};
use crate::ports::{Fabric, Publisher};

/// A [`WireSink`] that publishes every wire character (and node departure) on
/// `rig/<run>/bus/wire`. Publishing never blocks the hub; failures are counted and logged once.
pub struct WirePublisherSink {
    publisher: Publisher<WireSample>,
    published: u64,
    failures: u64,
}

impl WirePublisherSink {
    /// A sink publishing on `fabric`'s run.
    pub fn new(fabric: &Fabric) -> Result<Self, FabricError> {
        Ok(Self {
            publisher: fabric.publisher(&Topic::Wire)?,
            published: 0,
            failures: 0,
        })
    }

    /// The underlying publisher (e.g. for [`Publisher::wait_for_subscribers`]).
    pub fn publisher(&self) -> &Publisher<WireSample> {
        &self.publisher
    }

    /// Samples published.
    pub fn published(&self) -> u64 {
        self.published
    }

    /// Samples that failed to publish.
    pub fn failures(&self) -> u64 {
        self.failures
    }

    fn publish(&mut self, mut s: WireSample) {
        s.sent_mono_ns = crate::mono_now_ns();
        match self.publisher.send(s) {
            Ok(_) => self.published += 1,
            Err(e) => {
                if self.failures == 0 {
                    tracing::warn!(error = %e, "wire sample not published");
                }
                self.failures += 1;
            }
        }
    }
}

impl WireSink for WirePublisherSink {
    fn on_wire(&mut self, ev: &WireEvent) {
        self.publish(WireSample::from_event(ev));
    }

    fn on_node_event(&mut self, ev: &NodeEvent) {
        self.publish(WireSample {
            start_ns: ev.at_ns,
            end_ns: ev.at_ns,
            node: ev.node.0,
            kind: WIRE_KIND_NODE_GONE,
            ..WireSample::default()
        });
    }
}
