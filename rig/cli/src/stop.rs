//! Ctrl-C / SIGTERM: a flag the run loops poll, so they stop QEMU and clean up themselves.
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

/// Set when the user asked the rig to stop.
#[derive(Clone)]
pub struct StopFlag(Arc<AtomicBool>);

impl StopFlag {
    /// Installs the handler (once per process).
    pub fn install() -> Result<Self, String> {
        let flag = Arc::new(AtomicBool::new(false));
        let set = flag.clone();
        ctrlc::set_handler(move || set.store(true, Ordering::SeqCst))
            .map_err(|e| format!("cannot install the Ctrl-C handler: {e}"))?;
        Ok(StopFlag(flag))
    }

    /// Whether a stop was requested.
    pub fn is_set(&self) -> bool {
        self.0.load(Ordering::SeqCst)
    }

    /// The flag itself, for library code that polls it.
    pub fn flag(&self) -> Arc<AtomicBool> {
        self.0.clone()
    }
}
