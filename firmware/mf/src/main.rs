//! A multi-function board: servos, AX-12, DC motors. One image for every MF board: the bus
//! address comes from the 4 address switches (under QEMU, from the rig over the I/O link).
#![no_std]
#![no_main]

#[rtic::app(device = bsp::pac, peripherals = false)]
mod app {
    use bsp::BoardKind;

    #[shared]
    struct Shared {}

    #[local]
    struct Local {}

    #[init]
    fn init(cx: init::Context) -> (Shared, Local) {
        let mut board = bsp::init(cx.core.SYST, 1_000_000, 1_000_000);
        let address = board.read_straps(BoardKind::MultiFunction).address_switches;
        defmt::info!(
            "boot board={=str} address={=u8} version={=str} chip={=str}",
            BoardKind::MultiFunction.name(),
            address,
            bsp::firmware_version!(),
            bsp::CHIP
        );
        if !(1..=15).contains(&address) {
            defmt::error!(
                "address switches read {=u8}: an MF board needs 1..=15; it stays off the bus",
                address
            );
        }
        (Shared {}, Local {})
    }

    #[idle]
    fn idle(_: idle::Context) -> ! {
        bsp::idle_with_heartbeat()
    }
}
