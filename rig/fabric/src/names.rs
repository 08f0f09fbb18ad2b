//! Service naming: everything of one run lives under `rig/<run>/`.

use crate::error::FabricError;

/// Prefix of every service of the rig.
pub const PREFIX: &str = "rig";

fn check(what: &'static str, name: &str) -> Result<(), FabricError> {
    let bad = |why| {
        Err(FabricError::InvalidName {
            what,
            name: name.to_string(),
            why,
        })
    };
    if name.is_empty() {
        return bad("it is empty");
    }
    if name.len() > 48 {
        return bad("it is longer than 48 characters");
    }
    if !name
        .bytes()
        .all(|b| b.is_ascii_alphanumeric() || b == b'_' || b == b'-' || b == b'.')
    {
        return bad("only ASCII letters, digits, '_', '-' and '.' are allowed");
    }
    Ok(())
}

/// The name of one run (e.g. `ci-1234`, `bench.ax12`): `[A-Za-z0-9_.-]{1,48}`.
#[derive(Debug, Clone, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct RunName(String);

impl RunName {
    /// Validates a run name.
    pub fn new(name: &str) -> Result<Self, FabricError> {
        check("run", name)?;
        Ok(Self(name.to_string()))
    }

    /// A fresh unique-enough name: `<prefix>-<pid>-<unix ms>`.
    pub fn unique(prefix: &str) -> Result<Self, FabricError> {
        let ms = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map(|d| d.as_millis())
            .unwrap_or(0);
        Self::new(&format!("{prefix}-{}-{ms}", std::process::id()))
    }

    /// The name.
    pub fn as_str(&self) -> &str {
        &self.0
    }
}

impl std::fmt::Display for RunName {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

/// A service of a run.
#[derive(Debug, Clone, PartialEq, Eq, Hash)]
pub enum Topic {
    /// `rig/<run>/bus/wire`: [`WireSample`](crate::WireSample).
    Wire,
    /// `rig/<run>/io/<node>/actuators`: [`ActuatorCommand`](crate::ActuatorCommand).
    Actuators(String),
    /// `rig/<run>/plant/servos`: [`PlantServos`](crate::PlantServos).
    PlantServos,
    /// `rig/<run>/run`: [`RunInfo`](crate::RunInfo).
    Run,
}

impl Topic {
    /// The actuators topic of board `node` (validated).
    pub fn actuators(node: &str) -> Result<Self, FabricError> {
        check("node", node)?;
        Ok(Topic::Actuators(node.to_string()))
    }

    /// Full service name in `run`.
    pub fn service_name(&self, run: &RunName) -> String {
        match self {
            Topic::Wire => format!("{PREFIX}/{run}/bus/wire"),
            Topic::Actuators(node) => format!("{PREFIX}/{run}/io/{node}/actuators"),
            Topic::PlantServos => format!("{PREFIX}/{run}/plant/servos"),
            Topic::Run => format!("{PREFIX}/{run}/run"),
        }
    }
}

/// If `service` is a run service (`rig/<run>/run`), the run's name.
pub(crate) fn run_of_run_service(service: &str) -> Option<&str> {
    let rest = service.strip_prefix(PREFIX)?.strip_prefix('/')?;
    let run = rest.strip_suffix("/run")?;
    (!run.is_empty() && !run.contains('/')).then_some(run)
}
