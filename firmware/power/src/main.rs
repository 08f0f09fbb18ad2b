//! The power board: battery voltage and emergency stop, on a fixed bus address.
#![no_std]
#![no_main]

// The image's chip and board, which `rig flash` checks before writing it to a board.
bsp::board_id!(bsp::BoardKind::Power);

#[rtic::app(device = bsp::pac, peripherals = false)]
mod app {
    use bsp::BoardKind;

    /// The power board's fixed bus address.
    const ADDRESS: u8 = bus_protocol::Address::POWER.raw();

    #[shared]
    struct Shared {}

    #[local]
    struct Local {}

    #[init]
    fn init(cx: init::Context) -> (Shared, Local) {
        let mut board = bsp::init(cx.core.SYST, 1_000_000, 115_200);
        let _ = board.read_straps(BoardKind::Power);
        defmt::info!(
            "boot board={=str} address={=u8} version={=str} chip={=str}",
            BoardKind::Power.name(),
            ADDRESS,
            bsp::firmware_version!(),
            bsp::CHIP
        );
        (Shared {}, Local {})
    }

    #[idle]
    fn idle(_: idle::Context) -> ! {
        bsp::idle_with_heartbeat()
    }
}
