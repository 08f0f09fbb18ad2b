//! What real boards share: defmt over RTT to the debug probe, panics through panic-probe,
//! and a breakpoint to end a run (`probe-rs run` stops there).
use defmt_rtt as _;
use panic_probe as _;

/// Ends the run: a breakpoint the probe sees, then the core halts in a loop.
pub fn exit(_success: bool) -> ! {
    loop {
        cortex_m::asm::bkpt();
    }
}
