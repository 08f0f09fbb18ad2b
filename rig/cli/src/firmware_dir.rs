//! Where the board ELFs are: `$RIG_FIRMWARE_DIR`, else the firmware workspace's release
//! output in this checkout.
use std::path::PathBuf;

/// The directory holding the `ia`, `mf` and `power` ELFs.
pub fn firmware_dir() -> PathBuf {
    std::env::var_os("RIG_FIRMWARE_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|| {
            PathBuf::from(env!("CARGO_MANIFEST_DIR"))
                .join("../../firmware/target/thumbv7m-none-eabi/release")
        })
}

/// Where the real-chip ELFs are (`just firmware-lpc`): `$RIG_LPC_FIRMWARE_DIR`, else the
/// firmware workspace's `lpc` output in this checkout.
pub fn lpc_firmware_dir() -> PathBuf {
    std::env::var_os("RIG_LPC_FIRMWARE_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|| {
            PathBuf::from(env!("CARGO_MANIFEST_DIR"))
                .join("../../firmware/target/lpc/thumbv7m-none-eabi/release")
        })
}
