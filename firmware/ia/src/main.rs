//! The IA (strategy) board: the bus master. This image boots, reads its jumpers and reports
//! itself; the bus master, path finding and strategy come in later capabilities.
#![no_std]
#![no_main]

#[rtic::app(device = bsp::pac, peripherals = false)]
mod app {
    use bsp::BoardKind;

    /// The IA board is the bus master; its address is fixed.
    const ADDRESS: u8 = bus_protocol::Address::IA.raw();

    #[shared]
    struct Shared {}

    #[local]
    struct Local {}

    #[init]
    fn init(cx: init::Context) -> (Shared, Local) {
        let mut board = bsp::init(cx.core.SYST, 1_000_000, 115_200);
        let straps = board.read_straps(BoardKind::Ia);
        defmt::info!(
            "boot board={=str} address={=u8} version={=str} chip={=str} jumpers={=u8:#04x}",
            BoardKind::Ia.name(),
            ADDRESS,
            bsp::firmware_version!(),
            bsp::CHIP,
            straps.jumpers
        );
        (Shared {}, Local {})
    }

    #[idle]
    fn idle(_: idle::Context) -> ! {
        bsp::idle_with_heartbeat()
    }
}
