//! Why a run could not be carried out (assertion failures are not errors: see the report).
use std::path::PathBuf;

/// Why a run could not be carried out (assertion failures are not errors: see the report).
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum RunError {
    /// A firmware image is missing or unusable.
    #[error("node {node}: {source}")]
    Firmware {
        /// The node.
        node: String,
        /// Why.
        source: rig_qemu::FirmwareError,
    },
    /// QEMU could not start.
    #[error("node {node}: {source}")]
    Qemu {
        /// The node.
        node: String,
        /// Why.
        source: rig_qemu::QemuError,
    },
    /// QEMU did not reach its first barrier.
    #[error("node {node}: QEMU did not reach the lockstep barrier within {secs} s (is the plugin loaded? QEMU said: {log})")]
    NoBarrier {
        /// The node.
        node: String,
        /// Time allowed.
        secs: u64,
        /// What QEMU printed.
        log: String,
    },
    /// A stimulus cannot be encoded.
    #[error("stimulus {index}: {message}")]
    Stimulus {
        /// Index in the spec.
        index: usize,
        /// Why.
        message: String,
    },
    /// A spec node has no board on the bench.
    #[error("node {node} is not connected: map it to a board in the bench file (`[board.{node}]` with a `port`, or `qemu = true` to rehearse with QEMU)")]
    NotConnected {
        /// The node.
        node: String,
    },
    /// A native board in a bench run: its time is the rig's virtual clock, which a bench
    /// (on the host clock) does not have.
    #[error("node {node} is a native board, which runs on the rig's virtual clock only: a bench run is on the host clock (run it with `rig run` without --bench, or make it a QEMU or real board)")]
    NativeOnTheBench {
        /// The node.
        node: String,
    },
    /// The bus hub failed.
    #[error("bus hub: {0}")]
    Hub(String),
    /// Writing the outputs failed.
    #[error("writing {path}: {source}")]
    Output {
        /// The file.
        path: PathBuf,
        /// The error.
        source: std::io::Error,
    },
}
