//! Run descriptors: announcing a run and finding live ones.

use iceoryx2::prelude::*;
use iceoryx2::service::attribute::{AttributeKey, AttributeSet, AttributeValue};

use crate::error::{ipc, FabricError};
use crate::names::{run_of_run_service, RunName, Topic};
use crate::payload::{RunInfo, MAX_RUN_NODES, RUN_NODE_NAME_LEN};
use crate::ports::{make_node, pubsub_builder, Fabric, Publisher};

const KEY_BAUD: &str = "baud";
const KEY_NODES: &str = "nodes";
const KEY_START: &str = "start_unix_ns";
const KEY_PID: &str = "pid";

/// What a run is: the bus's nodes (by node id) and baud rate.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RunDescription {
    /// The run.
    pub run: RunName,
    /// Node names, indexed by `bus_hub::NodeId`.
    pub nodes: Vec<String>,
    /// Bus baud rate.
    pub baud: u32,
    /// Wall-clock start, ns since the Unix epoch.
    pub start_unix_ns: u64,
    /// Process id of the run's owner.
    pub pid: u32,
}

impl RunDescription {
    /// A description of a run starting now in this process.
    pub fn new(run: RunName, nodes: Vec<String>, baud: u32) -> Self {
        let start_unix_ns = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map(|d| d.as_nanos() as u64)
            .unwrap_or(0);
        Self {
            run,
            nodes,
            baud,
            start_unix_ns,
            pid: std::process::id(),
        }
    }

    /// The name of node `id`, or `"#<id>"` if unknown.
    pub fn node_label(&self, id: u16) -> String {
        self.nodes
            .get(usize::from(id))
            .cloned()
            .unwrap_or_else(|| format!("#{id}"))
    }

    /// As a fixed-size payload (names truncated to [`RUN_NODE_NAME_LEN`] bytes, at most
    /// [`MAX_RUN_NODES`] nodes).
    pub fn to_info(&self) -> RunInfo {
        let mut info = RunInfo {
            start_unix_ns: self.start_unix_ns,
            baud: self.baud,
            pid: self.pid,
            node_count: self.nodes.len().min(MAX_RUN_NODES) as u16,
            _pad: [0; 6],
            node_names: [[0; RUN_NODE_NAME_LEN]; MAX_RUN_NODES],
        };
        for (slot, name) in info.node_names.iter_mut().zip(&self.nodes) {
            let mut end = name.len().min(RUN_NODE_NAME_LEN);
            while !name.is_char_boundary(end) {
                end -= 1;
            }
            slot[..end].copy_from_slice(&name.as_bytes()[..end]);
        }
        info
    }

    fn attributes(&self) -> Result<AttributeSpecifier, FabricError> {
        let svc = Topic::Run.service_name(&self.run);
        let nodes = if self.nodes.is_empty() {
            "-".to_string()
        } else {
            self.nodes.join(",")
        };
        if self.nodes.iter().any(|n| n.contains(',') || n.is_empty()) {
            return Err(FabricError::BadRunDescription {
                run: self.run.to_string(),
                why: "node names must be non-empty and contain no ','".into(),
            });
        }
        let mut spec = AttributeSpecifier::new();
        for (k, v) in [
            (KEY_BAUD, self.baud.to_string()),
            (KEY_NODES, nodes),
            (KEY_START, self.start_unix_ns.to_string()),
            (KEY_PID, self.pid.to_string()),
        ] {
            let key = AttributeKey::try_from(k).map_err(ipc("build an attribute key", &svc))?;
            let val = AttributeValue::try_from(v.as_str())
                .map_err(ipc("build an attribute value (node list too long?)", &svc))?;
            spec = spec
                .define(&key, &val)
                .map_err(ipc("define an attribute", &svc))?;
        }
        Ok(spec)
    }

    fn from_attributes(run: RunName, attrs: &AttributeSet) -> Result<Self, FabricError> {
        let get = |k: &str| -> Result<String, FabricError> {
            let bad = |why: String| FabricError::BadRunDescription {
                run: run.to_string(),
                why,
            };
            let key = AttributeKey::try_from(k).map_err(|e| bad(format!("{e:?}")))?;
            let v = attrs
                .key_value(&key, 0)
                .ok_or_else(|| bad(format!("attribute `{k}` missing")))?;
            std::str::from_utf8(v.as_bytes())
                .map(str::to_string)
                .map_err(|_| bad(format!("attribute `{k}` is not UTF-8")))
        };
        let num = |k: &str| -> Result<u64, FabricError> {
            get(k)?.parse().map_err(|_| FabricError::BadRunDescription {
                run: run.to_string(),
                why: format!("attribute `{k}` is not a number"),
            })
        };
        let nodes = get(KEY_NODES)?;
        let nodes = if nodes == "-" {
            Vec::new()
        } else {
            nodes.split(',').map(str::to_string).collect()
        };
        Ok(Self {
            nodes,
            baud: num(KEY_BAUD)? as u32,
            start_unix_ns: num(KEY_START)?,
            pid: num(KEY_PID)? as u32,
            run,
        })
    }
}

/// A live run's announcement: while it exists, the run is listed by [`list_runs`] and
/// [`Fabric::describe_run`] works. Drop it when the run ends.
pub struct RunAnnouncement {
    publisher: Publisher<RunInfo>,
    description: RunDescription,
}

impl RunAnnouncement {
    /// The description.
    pub fn description(&self) -> &RunDescription {
        &self.description
    }

    /// Hands the [`RunInfo`] history sample to subscribers that connected since the last call
    /// (call now and then from the run's main loop if `RunInfo` subscribers are used).
    pub fn refresh(&self) -> Result<(), FabricError> {
        self.publisher.refresh()
    }
}

impl Fabric {
    /// Announces this fabric's run: creates `rig/<run>/run` with the description as service
    /// attributes and publishes one [`RunInfo`] (history 1). Fails if the run name is in use.
    pub fn announce_run(
        &self,
        nodes: &[String],
        baud: u32,
    ) -> Result<RunAnnouncement, FabricError> {
        let description = RunDescription::new(self.run().clone(), nodes.to_vec(), baud);
        let sname = Topic::Run.service_name(self.run());
        let name = ServiceName::new(&sname).map_err(ipc("build the service name", &sname))?;
        let svc = pubsub_builder::<RunInfo>(self.node(), &name)
            .create_with_attributes(&description.attributes()?)
            .map_err(ipc(
                "create the run service (is the run name already in use?)",
                &sname,
            ))?;
        let publisher = Publisher::from_parts(svc, sname)?;
        publisher.send(description.to_info())?;
        Ok(RunAnnouncement {
            publisher,
            description,
        })
    }

    /// Reads the description of run `run` (this fabric's or another).
    pub fn describe_run(&self, run: &RunName) -> Result<RunDescription, FabricError> {
        let sname = Topic::Run.service_name(run);
        let name = ServiceName::new(&sname).map_err(ipc("build the service name", &sname))?;
        let svc = pubsub_builder::<RunInfo>(self.node(), &name)
            .open()
            .map_err(ipc("open the run service (is the run live?)", &sname))?;
        RunDescription::from_attributes(run.clone(), svc.attributes())
    }
}

/// Lists live runs (those with an announcement), after cleaning up dead processes' resources.
pub fn list_runs() -> Result<Vec<RunDescription>, FabricError> {
    // A node of our own, so dead nodes are cleaned up before listing.
    let _node = make_node("rig/list-runs")?;
    let mut found = Vec::new();
    let mut bad = None;
    ipc::Service::list(Config::global_config(), |svc| {
        let name = svc.static_details.name().as_str();
        if let Some(run) = run_of_run_service(name) {
            match RunName::new(run)
                .and_then(|r| RunDescription::from_attributes(r, svc.static_details.attributes()))
            {
                Ok(d) => found.push(d),
                Err(e) => bad = Some(e),
            }
        }
        CallbackProgression::Continue
    })
    .map_err(ipc("list services", "rig/*/run"))?;
    if let Some(e) = bad {
        tracing::warn!(error = %e, "ignored a malformed run service");
    }
    found.sort_by(|a, b| a.run.cmp(&b.run));
    Ok(found)
}
