//! A multi-function board: servos, AX-12, DC motors. One image for every MF board: the bus
//! address comes from the 4 address switches (under QEMU, from the rig over the I/O link).
//!
//! The behaviour is `board_logic::mf::MfBoard`, a portable state machine; this app only glues
//! it to interrupts and peripherals:
//! - the bus UART's RX interrupt feeds it byte by byte and sends its answer at once, logging
//!   `latency q_end=<µs> a_start=<µs>` (guest clock) for each answered question;
//! - the idle loop runs its 1 ms `poll` (PWM interpolation, AX-12 sequencer on the aux UART)
//!   and forwards PWM outputs (under QEMU over the I/O link).
#![no_std]
#![no_main]

mod io;

#[rtic::app(device = bsp::pac, peripherals = false)]
mod app {
    use board_logic::mf::{MfBoard, MfConfig};
    use bsp::BoardKind;
    use bus_protocol::Address;

    use crate::io::{Ax12Uart, PwmOutputs};

    #[shared]
    struct Shared {
        board: Option<MfBoard>,
    }

    #[local]
    struct Local {
        bus: bsp::Uart,
        ax12: Ax12Uart,
        pwm: PwmOutputs,
    }

    #[init]
    fn init(cx: init::Context) -> (Shared, Local) {
        let mut board = bsp::init(cx.core.SYST, 1_000_000, 1_000_000);
        let switches = board.read_straps(BoardKind::MultiFunction).address_switches;
        defmt::info!(
            "boot board={=str} address={=u8} version={=str} chip={=str}",
            BoardKind::MultiFunction.name(),
            switches,
            bsp::firmware_version!(),
            bsp::CHIP
        );
        let (mut bus, aux, pwm) = board.into_parts();
        let logic = match Address::multi_function(switches) {
            Ok(address) => {
                bus.listen_rx();
                Some(MfBoard::new(address, MfConfig::DEFAULT))
            }
            Err(_) => {
                defmt::error!(
                    "address switches read {=u8}: an MF board needs 1..=15; it stays off the bus",
                    switches
                );
                None
            }
        };
        (
            Shared { board: logic },
            Local {
                bus,
                ax12: Ax12Uart::new(aux),
                pwm: PwmOutputs::new(pwm),
            },
        )
    }

    /// The bus RX interrupt: the latency-critical path. Drains the FIFO (QEMU's PL011 raises
    /// the interrupt only on empty → non-empty) and answers a poll as soon as it is complete.
    #[task(binds = UART0, shared = [board], local = [bus, q_end: u64 = 0], priority = 2)]
    fn bus_rx(mut cx: bus_rx::Context) {
        let bus = cx.local.bus;
        let q_end = cx.local.q_end;
        cx.shared.board.lock(|board| {
            let Some(board) = board.as_mut() else { return };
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
        bus.clear_rx_interrupt();
    }

    #[idle(shared = [board], local = [ax12, pwm])]
    fn idle(mut cx: idle::Context) -> ! {
        let mut last_tick = bsp::time::now_ms();
        let mut last_alive = last_tick;
        loop {
            cortex_m::asm::wfi();
            let now_ms = bsp::time::now_ms();
            if now_ms == last_tick {
                continue;
            }
            last_tick = now_ms;
            let now = bsp::time::now_us();
            let (ax12, pwm) = (&mut *cx.local.ax12, &mut *cx.local.pwm);
            cx.shared.board.lock(|board| {
                if let Some(board) = board.as_mut() {
                    let _ = board.on_bus_idle(now);
                    board.poll(now, pwm, ax12);
                }
            });
            pwm.flush();
            if now_ms.wrapping_sub(last_alive) >= 1000 {
                last_alive = now_ms;
                defmt::info!("alive uptime_ms={=u32}", now_ms);
            }
        }
    }
}
