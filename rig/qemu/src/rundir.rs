//! A private run directory (mode 0700) for one run's sockets and files, removed on drop.
use std::path::{Path, PathBuf};

/// A directory only this user can enter, deleted with everything in it when dropped.
#[derive(Debug)]
pub struct RunDir {
    dir: tempfile::TempDir,
}

impl RunDir {
    /// Creates `rig-<name>-XXXXXX` under the system temp dir (mode 0700: sockets in it are
    /// reachable by this user only).
    pub fn new(name: &str) -> std::io::Result<Self> {
        let dir = tempfile::Builder::new()
            .prefix(&format!("rig-{name}-"))
            .tempdir()?;
        use std::os::unix::fs::PermissionsExt;
        std::fs::set_permissions(dir.path(), std::fs::Permissions::from_mode(0o700))?;
        Ok(RunDir { dir })
    }

    /// The directory.
    pub fn path(&self) -> &Path {
        self.dir.path()
    }

    /// A path inside the directory.
    pub fn join(&self, name: &str) -> PathBuf {
        self.dir.path().join(name)
    }
}
