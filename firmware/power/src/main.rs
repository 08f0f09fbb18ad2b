//! The power board: battery voltage, low-battery alarm, emergency stop and the 30 A MOSFET
//! that feeds the motors, on the fixed bus address `0x10`.
//!
//! The behaviour is `board_logic::power::PowerBoard`, a portable state machine (rules there);
//! this app only glues it to interrupts and pins:
//! - the bus UART's RX interrupt feeds it byte by byte and sends its answer at once, logging
//!   `latency q_end=<µs> a_start=<µs>` (guest clock) for each answered question;
//! - the inputs' interrupt (`INPUTS`: under QEMU the I/O link, on the LPC1347 the e-stop pin)
//!   takes the e-stop level and battery readings and drives the MOSFET in the same handler,
//!   so an e-stop press opens it within the interrupt's latency (microseconds);
//! - the idle loop wakes after every interrupt (those two and the 1 kHz tick) and runs the
//!   periodic path: the inputs again (the LPC1347's ADC is sampled there), the bus idle check
//!   and the periodic `BatteryReport`.
#![no_std]
#![no_main]

// The image's chip and board, which `rig flash` checks before writing it to a board.
bsp::board_id!(bsp::BoardKind::Power);

#[rtic::app(device = bsp::pac, peripherals = false)]
mod app {
    use board_logic::power::{PowerBoard, PowerConfig};
    use bsp::{BoardKind, PowerInput, PowerInputs, PowerSwitch};

    /// The power board's fixed bus address.
    const ADDRESS: u8 = bus_protocol::Address::POWER.raw();

    #[cfg(feature = "qemu")]
    type Inputs = bsp::PowerLinkInputs;
    #[cfg(feature = "qemu")]
    type Switch = bsp::PowerLinkSwitch;
    #[cfg(feature = "lpc1347")]
    type Inputs = bsp::PowerPins;
    #[cfg(feature = "lpc1347")]
    type Switch = bsp::PowerOutputPins;

    #[shared]
    struct Shared {
        board: PowerBoard,
        pins: Pins,
    }

    /// The inputs and outputs, shared by the inputs' interrupt and the idle loop.
    pub struct Pins {
        inputs: Inputs,
        switch: Switch,
    }

    impl Pins {
        /// Takes every pending reading into `board` and drives the outputs after each.
        fn service(&mut self, board: &mut PowerBoard) {
            while let Some(input) = self.inputs.next() {
                let now = bsp::time::now_us();
                let out = match input {
                    PowerInput::Estop { pressed } => board.on_estop(pressed, now),
                    PowerInput::BatteryAdc { counts } => board.on_battery_adc(counts, now),
                };
                // Driven before the log line: the pin first.
                self.switch.set(out.mosfet_on, out.low_battery);
                if let PowerInput::Estop { pressed } = input {
                    defmt::info!(
                        "estop pressed={=bool} mosfet_on={=bool}",
                        pressed,
                        out.mosfet_on
                    );
                }
            }
        }
    }

    #[local]
    struct Local {
        bus: bsp::Uart,
    }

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
        let (mut bus, inputs, mut switch) = board.power_io();
        let logic = PowerBoard::new(PowerConfig::DEFAULT);
        let out = logic.outputs();
        switch.set(out.mosfet_on, out.low_battery);
        bus.listen_rx();
        (
            Shared {
                board: logic,
                pins: Pins { inputs, switch },
            },
            Local { bus },
        )
    }

    /// The bus RX interrupt: answers a poll or an order as soon as it is complete.
    #[task(binds = BUS_UART, shared = [board], local = [bus, q_end: u64 = 0], priority = 2)]
    fn bus_rx(mut cx: bus_rx::Context) {
        let bus = cx.local.bus;
        let q_end = cx.local.q_end;
        bus.clear_rx_interrupt();
        cx.shared.board.lock(|board| {
            while let Some(byte) = bus.read() {
                let now = bsp::time::now_us();
                let out = board.on_bus_byte(byte, now);
                if out.question_end {
                    *q_end = now;
                }
                if let Some(answer) = out.answer {
                    let a_start = bsp::time::now_us();
                    for &b in answer.iter() {
                        bus.write_byte(b);
                    }
                    defmt::info!("latency q_end={=u64} a_start={=u64}", *q_end, a_start);
                }
            }
        });
    }

    /// The inputs' interrupt: the e-stop acts here, before anything else.
    #[task(binds = INPUTS, shared = [board, pins], priority = 3)]
    fn inputs(cx: inputs::Context) {
        (cx.shared.board, cx.shared.pins).lock(|board, pins| {
            pins.inputs.clear_interrupt();
            pins.service(board);
        });
    }

    #[idle(shared = [board, pins])]
    fn idle(mut cx: idle::Context) -> ! {
        let mut last_alive = bsp::time::now_ms();
        loop {
            bsp::wait_for_interrupt();
            let now = bsp::time::now_us();
            (&mut cx.shared.board, &mut cx.shared.pins).lock(|board, pins| {
                pins.service(board);
                // A frame completed by the idle check came too late to be answered.
                let _ = board.tick(now);
                // A SetPower the bus interrupt took changes the outputs too.
                let out = board.outputs();
                pins.switch.set(out.mosfet_on, out.low_battery);
            });
            let now_ms = (now / 1000) as u32;
            if now_ms.wrapping_sub(last_alive) >= 1000 {
                last_alive = now_ms;
                defmt::info!("alive uptime_ms={=u32}", now_ms);
            }
        }
    }
}
