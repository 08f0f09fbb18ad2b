//! Paths of the images the project builds, for the tests.
#![allow(dead_code)]
use std::path::{Path, PathBuf};

/// The repository root.
pub fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// A built file; panics saying which recipe builds it when it is missing (CI's `just test`
/// builds every one first).
pub fn built(relative: &str, recipe: &str) -> PathBuf {
    let path = root().join(relative);
    assert!(
        path.exists(),
        "{} is missing: build it with `{recipe}` (`just test` does)",
        path.display()
    );
    path
}

/// A flash algorithm ELF (`just flash-algos`).
pub fn algo(name: &str) -> PathBuf {
    built(
        &format!("firmware/target/flash-algo/thumbv7m-none-eabi/release/{name}"),
        "just flash-algos",
    )
}

/// A real-chip board image (`just firmware-lpc`).
pub fn lpc_image(board: &str) -> PathBuf {
    built(
        &format!("firmware/target/lpc/thumbv7m-none-eabi/release/{board}"),
        "just firmware-lpc",
    )
}

/// A QEMU board image (`just firmware`).
pub fn qemu_image(board: &str) -> PathBuf {
    built(
        &format!("firmware/target/thumbv7m-none-eabi/release/{board}"),
        "just firmware",
    )
}
