//! A multi-function board: servos, AX-12, DC motors. One image for every MF board: the bus
//! address comes from the 4 address switches (under QEMU, from the rig over the I/O link).
//!
//! The behaviour is `board_logic::mf::MfBoard`, a portable state machine; this app only glues
//! it to interrupts and peripherals:
//! - the bus UART's RX interrupt feeds it byte by byte and sends its answer at once, logging
//!   `latency q_end=<µs> a_start=<µs>` (guest clock) for each answered question;
//! - the aux UART's RX interrupt queues the AX-12s' answers;
//! - the idle loop wakes after every interrupt (those two and the 1 kHz tick), runs the
//!   periodic path (idle-line check, PWM ramps, AX-12 sequencer) and forwards PWM outputs
//!   (under QEMU over the I/O link);
//! - the motion control step runs in the idle loop on every second tick of the 1 kHz SysTick
//!   (500 Hz, `motion::Config::DEFAULT.period_s`; the rate is argued there: ~9 300
//!   instructions a step, 5.3 % of a 120 MHz LPC1769 at 500 Hz against 10.7 % at 1 kHz),
//!   reading the encoder counters and setting the motor duties through the bsp's
//!   `Encoders`/`Motors` (under QEMU over the I/O link). Without encoder counts (under QEMU,
//!   a scenario without a chassis) no step runs.
#![no_std]
#![no_main]

mod io;

// The image's chip and board, which `rig flash` checks before writing it to a board.
bsp::board_id!(bsp::BoardKind::MultiFunction);

#[rtic::app(device = bsp::pac, peripherals = false)]
mod app {
    use board_logic::mf::{duty_units, wire_state};
    use board_logic::mf::{MfBoard, MfConfig};
    use bsp::{BoardKind, Encoders, Motors};
    use bus_protocol::Address;
    use bus_protocol::MotionState;
    use heapless::spsc::Queue;

    use crate::io::{Ax12Rx, Ax12Uart, PwmOutputs, AX12_RX_QUEUE};

    #[shared]
    struct Shared {
        board: Option<MfBoard>,
    }

    #[local]
    struct Local {
        bus: bsp::Uart,
        aux_rx: Ax12Rx,
        ax12: Ax12Uart,
        pwm: PwmOutputs,
        encoders: bsp::EncoderInputs,
        motors: bsp::MotorOutputs,
        /// Test images only: how long each answer is held back (µs).
        answer_delay: u64,
    }

    #[init(local = [aux_queue: Queue<u8, AX12_RX_QUEUE> = Queue::new()])]
    fn init(cx: init::Context) -> (Shared, Local) {
        let mut board = bsp::init(cx.core.SYST, 1_000_000, 1_000_000);
        let straps = board.read_straps(BoardKind::MultiFunction);
        let switches = straps.address_switches;
        // Test images only (feature `test-answer-delay`): see Cargo.toml.
        let answer_delay = if cfg!(feature = "test-answer-delay") {
            let us = u64::from(straps.jumpers) * 10;
            defmt::warn!("test image: answers held back {=u64} µs", us);
            us
        } else {
            0
        };
        defmt::info!(
            "boot board={=str} address={=u8} version={=str} chip={=str}",
            BoardKind::MultiFunction.name(),
            switches,
            bsp::firmware_version!(),
            bsp::CHIP
        );
        let (encoders, motors) = board.drive_io();
        let (mut bus, aux, pwm) = board.into_parts();
        let (aux_tx, mut aux_rx) = bsp::split(aux);
        let config = MfConfig::DEFAULT;
        let logic = match Address::multi_function(switches) {
            Ok(address) => {
                bus.listen_rx();
                aux_rx.listen_rx();
                Some(MfBoard::new(address, config))
            }
            Err(_) => {
                defmt::error!(
                    "address switches read {=u8}: an MF board needs 1..=15; it stays off the bus",
                    switches
                );
                None
            }
        };
        let (producer, consumer) = cx.local.aux_queue.split();
        (
            Shared { board: logic },
            Local {
                bus,
                aux_rx: Ax12Rx {
                    uart: aux_rx,
                    queue: producer,
                },
                ax12: Ax12Uart::new(aux_tx, consumer),
                pwm: PwmOutputs::new(pwm),
                encoders,
                motors,
                answer_delay,
            },
        )
    }

    fn state_name(state: MotionState) -> &'static str {
        match state {
            MotionState::Idle => "idle",
            MotionState::Moving => "moving",
            MotionState::Arrived => "arrived",
            _ => "blocked",
        }
    }

    /// The bus RX interrupt: the latency-critical path. Drains the FIFO (QEMU's PL011 raises
    /// the interrupt only on empty → non-empty) and answers a poll as soon as it is complete.
    #[task(binds = BUS_UART, shared = [board], local = [bus, q_end: u64 = 0, answer_delay], priority = 2)]
    fn bus_rx(mut cx: bus_rx::Context) {
        let bus = cx.local.bus;
        let answer_delay = *cx.local.answer_delay;
        let q_end = cx.local.q_end;
        // Cleared before draining: a byte that arrives after the last read raises it again
        // (cleared after, that byte would wait for the next one).
        bus.clear_rx_interrupt();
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
                    if cfg!(feature = "test-answer-delay") {
                        while bsp::time::now_us() < a_start + answer_delay {}
                    }
                    for &b in answer.iter() {
                        bus.write_byte(b);
                    }
                    defmt::info!("latency q_end={=u64} a_start={=u64}", *q_end, a_start);
                }
            }
        });
    }

    /// The AX-12 bus RX interrupt: queues the servos' answers; returning wakes the idle loop,
    /// whose sequencer takes them at once.
    #[task(binds = AUX_UART, local = [aux_rx], priority = 1)]
    fn aux_rx(cx: aux_rx::Context) {
        cx.local.aux_rx.drain();
    }

    #[idle(shared = [board], local = [ax12, pwm, encoders, motors])]
    fn idle(mut cx: idle::Context) -> ! {
        let mut last_alive = bsp::time::now_ms();
        let period_us = (motion::Config::DEFAULT.period_s * 1e6) as u64;
        let mut next_step_us = 0u64;
        let mut last_state = MotionState::Idle;
        loop {
            bsp::wait_for_interrupt();
            let now = bsp::time::now_us();
            let (ax12, pwm) = (&mut *cx.local.ax12, &mut *cx.local.pwm);
            // Read at every wake-up: under QEMU this drains the link's receive FIFO.
            let counts = cx.local.encoders.counts();
            let step = now >= next_step_us;
            if step {
                // The next multiple of the period: steps stay on the tick grid.
                next_step_us = (now / period_us + 1) * period_us;
            }
            let drive = cx.shared.board.lock(|board| {
                let board = board.as_mut()?;
                // A frame completed by the idle check came too late to be answered.
                let _ = board.check_bus_idle(now);
                board.poll(now, pwm, ax12);
                match (step, counts) {
                    (true, Some((left, right))) => {
                        let drive = board.motion_step(now, left, right);
                        let ctrl = board.motion().controller();
                        Some((drive, wire_state(ctrl.state()), ctrl.pose()))
                    }
                    _ => None,
                }
            });
            if let Some((d, state, pose)) = drive {
                cx.local.motors.set(duty_units(d.left), duty_units(d.right));
                if state != last_state {
                    last_state = state;
                    // The odometry in full precision at each state change, for the rig.
                    defmt::info!(
                        "motion state={=str} x_mm={=f32} y_mm={=f32} theta_mrad={=f32}",
                        state_name(state),
                        pose.x_mm,
                        pose.y_mm,
                        pose.theta_rad * 1000.0
                    );
                }
            }
            pwm.flush();
            let now_ms = (now / 1000) as u32;
            if now_ms.wrapping_sub(last_alive) >= 1000 {
                last_alive = now_ms;
                defmt::info!("alive uptime_ms={=u32}", now_ms);
            }
        }
    }
}
