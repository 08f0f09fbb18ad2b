//! Mapping a node's region: the rig creates it (an anonymous `memfd`, so nothing is left in
//! `/dev/shm` whatever happens to either process), QEMU's plugin opens it by the path
//! `/proc/<rig pid>/fd/<fd>`.
use std::ffi::CString;
use std::io;
use std::ptr::NonNull;
use std::sync::atomic::Ordering;

use crate::layout::{NodeShm, LAYOUT_VERSION, MAGIC, REGION_SIZE};

/// Why a region could not be created or opened.
#[derive(Debug, thiserror::Error)]
pub enum RegionError {
    /// A system call failed.
    #[error("shared memory: {action}: {source}")]
    Os {
        /// What was being done.
        action: &'static str,
        /// The OS error.
        #[source]
        source: io::Error,
    },
    /// The region is not one of ours.
    #[error("shared memory at {path} is not a lockstep region (magic {magic:#018x}, layout version {version}; this build expects version {LAYOUT_VERSION}): the rig and the plugin come from different builds, rebuild both")]
    Foreign {
        /// Its path.
        path: String,
        /// The magic found.
        magic: u64,
        /// The version found.
        version: u32,
    },
}

fn os(action: &'static str) -> impl FnOnce(io::Error) -> RegionError {
    move |source| RegionError::Os { action, source }
}

/// A mapped [`NodeShm`]. Dropping it unmaps it (and closes the memfd on the rig's side).
#[derive(Debug)]
pub struct Region {
    ptr: NonNull<NodeShm>,
    fd: libc::c_int,
}

// SAFETY: every field of `NodeShm` that both sides touch is atomic; the ring entries are
// published through `tx_head` with Release/Acquire.
unsafe impl Send for Region {}
// SAFETY: as above.
unsafe impl Sync for Region {}

fn map(fd: libc::c_int) -> Result<NonNull<NodeShm>, RegionError> {
    // SAFETY: mapping a file we hold open, shared, with the length it has.
    let p = unsafe {
        libc::mmap(
            std::ptr::null_mut(),
            REGION_SIZE,
            libc::PROT_READ | libc::PROT_WRITE,
            libc::MAP_SHARED,
            fd,
            0,
        )
    };
    if p == libc::MAP_FAILED {
        return Err(os("mmap")(io::Error::last_os_error()));
    }
    Ok(NonNull::new(p.cast()).expect("mmap returned a non-null mapping"))
}

impl Region {
    /// Creates a zeroed region for node `name` (the rig's side).
    pub fn create(name: &str) -> Result<Region, RegionError> {
        let cname = CString::new(format!("rig-lockstep-{name}")).unwrap_or_default();
        // SAFETY: plain memfd_create with a valid C string. No MFD_CLOEXEC is needed either
        // way: QEMU opens it through /proc, not by inheritance.
        let fd = unsafe { libc::memfd_create(cname.as_ptr(), libc::MFD_CLOEXEC) };
        if fd < 0 {
            return Err(os("memfd_create")(io::Error::last_os_error()));
        }
        // SAFETY: fd is ours.
        if unsafe { libc::ftruncate(fd, REGION_SIZE as libc::off_t) } != 0 {
            let e = io::Error::last_os_error();
            // SAFETY: closing our own fd.
            unsafe { libc::close(fd) };
            return Err(os("ftruncate")(e));
        }
        let ptr = match map(fd) {
            Ok(p) => p,
            Err(e) => {
                // SAFETY: closing our own fd.
                unsafe { libc::close(fd) };
                return Err(e);
            }
        };
        let region = Region { ptr, fd };
        let shm = region.shm();
        shm.rig.version.store(LAYOUT_VERSION, Ordering::Relaxed);
        shm.rig.magic.store(MAGIC, Ordering::Release);
        Ok(region)
    }

    /// The path another process of the same user opens the region by.
    pub fn path(&self) -> String {
        format!("/proc/{}/fd/{}", std::process::id(), self.fd)
    }

    /// Opens a region the rig created (the plugin's side) and checks it is ours.
    pub fn open(path: &str) -> Result<Region, RegionError> {
        let cpath = CString::new(path).map_err(|e| os("opening the region")(e.into()))?;
        // SAFETY: plain open(2).
        let fd = unsafe { libc::open(cpath.as_ptr(), libc::O_RDWR | libc::O_CLOEXEC) };
        if fd < 0 {
            return Err(os("opening the region")(io::Error::last_os_error()));
        }
        let ptr = map(fd);
        // SAFETY: the mapping keeps the memory alive; the fd is no longer needed.
        unsafe { libc::close(fd) };
        let region = Region { ptr: ptr?, fd: -1 };
        let (magic, version) = (
            region.shm().rig.magic.load(Ordering::Acquire),
            region.shm().rig.version.load(Ordering::Relaxed),
        );
        if magic != MAGIC || version != LAYOUT_VERSION {
            return Err(RegionError::Foreign {
                path: path.to_string(),
                magic,
                version,
            });
        }
        Ok(region)
    }

    /// Stops the plugin from waiting for grants (the node is being shut down): its vCPU runs
    /// freely from then on, so QEMU can act on a signal (a parked vCPU blocks SIGTERM).
    pub fn release(&self) {
        self.shm().rig.release.store(1, Ordering::Release);
        crate::spin::Futex {
            word: &self.shm().rig.grant_word,
            sleeping: &self.shm().plugin.plugin_sleeping,
        }
        .wake();
    }

    /// The mapped layout.
    pub fn shm(&self) -> &NodeShm {
        // SAFETY: the mapping is REGION_SIZE bytes, page aligned, alive as long as `self`;
        // all-zero bytes are a valid `NodeShm` (atomics and integers).
        unsafe { self.ptr.as_ref() }
    }
}

impl Drop for Region {
    fn drop(&mut self) {
        // SAFETY: unmapping our own mapping; closing our own fd.
        unsafe {
            libc::munmap(self.ptr.as_ptr().cast(), REGION_SIZE);
            if self.fd >= 0 {
                libc::close(self.fd);
            }
        }
    }
}
