//! Errors.

/// Errors of the fabric. iceoryx2's own errors are kept as text (`detail`) next to what the
/// fabric was doing (`action`) and on which service.
#[derive(Debug, thiserror::Error)]
pub enum FabricError {
    /// A run, node or topic name is not acceptable.
    #[error("invalid {what} name `{name}`: {why}")]
    InvalidName {
        /// Kind of name ("run", "node").
        what: &'static str,
        /// The rejected name.
        name: String,
        /// Why.
        why: &'static str,
    },
    /// An iceoryx2 operation failed.
    #[error("iceoryx2 failed to {action} ({service}): {detail}")]
    Ipc {
        /// What the fabric was doing.
        action: &'static str,
        /// Service (or node) concerned.
        service: String,
        /// iceoryx2's error.
        detail: String,
    },
    /// A run description could not be read.
    #[error("run `{run}` has no usable description: {why}")]
    BadRunDescription {
        /// The run.
        run: String,
        /// What is wrong.
        why: String,
    },
    /// A wait for peers timed out.
    #[error("timed out after {waited:?} waiting for {what} on {service}")]
    Timeout {
        /// What was awaited.
        what: String,
        /// Service concerned.
        service: String,
        /// How long.
        waited: std::time::Duration,
    },
}

pub(crate) fn ipc<E: core::fmt::Debug>(
    action: &'static str,
    service: impl Into<String>,
) -> impl FnOnce(E) -> FabricError {
    let service = service.into();
    move |e| FabricError::Ipc {
        action,
        service,
        detail: format!("{e:?}"),
    }
}
