//! The IA's bus behind board-logic's `IaIo`: the bus UART's transmit half (the idle loop
//! sends), a queue the RX interrupt fills with timestamped bytes, and the defmt log of the
//! master's events and of the match (`match <what> key=value ...`: the words of
//! `board_logic::ia::log`, which the rig's native IA board writes alike).
use board_logic::ia::{action_name, log, EndReason, IaIo, MatchEvent};
use board_logic::master::{MasterEvent, MasterIo, Question};
use heapless::spsc::{Consumer, Producer};
use strategy::Event;

/// Bytes the RX interrupt can queue before the idle loop takes them: a whole answer (at most
/// 128 bytes; the idle loop drains the queue continuously).
pub const RX_QUEUE: usize = 128;

/// The RX interrupt's side: drains the UART into the queue with each byte's arrival time.
pub struct BusRx {
    pub uart: bsp::UartRx,
    pub queue: Producer<'static, (u8, u64), RX_QUEUE>,
}

impl BusRx {
    pub fn drain(&mut self) {
        // Cleared first: a byte arriving after the last read raises it again.
        self.uart.clear_rx_interrupt();
        while let Some(b) = self.uart.read() {
            // A full queue drops the byte: the master sees a broken frame and a timeout.
            let _ = self.queue.enqueue((b, bsp::time::now_us()));
        }
    }
}

/// The idle loop's side of the bus.
pub struct BusIo {
    tx: bsp::UartTx,
    rx: Consumer<'static, (u8, u64), RX_QUEUE>,
}

impl BusIo {
    pub fn new(tx: bsp::UartTx, rx: Consumer<'static, (u8, u64), RX_QUEUE>) -> Self {
        BusIo { tx, rx }
    }

    /// The next received byte and its arrival time (µs).
    pub fn next_byte(&mut self) -> Option<(u8, u64)> {
        self.rx.dequeue()
    }

    /// Whether a received byte waits.
    pub fn pending(&self) -> bool {
        self.rx.ready()
    }
}

impl MasterIo for BusIo {
    fn send(&mut self, bytes: &[u8]) {
        for &b in bytes {
            self.tx.write_byte(b);
        }
    }

    fn event(&mut self, event: MasterEvent) {
        match event {
            MasterEvent::Answered {
                address,
                question,
                latency_us,
                frames,
                ..
            } => defmt::info!(
                "answer address={=u8} latency_us={=u32} frames={=u8} to={}",
                address.raw(),
                latency_us,
                frames,
                question
            ),
            // Discovery and probes of empty addresses are expected to go unanswered.
            MasterEvent::Timeout {
                address,
                question: Question::Poll | Question::Order,
                misses,
                ..
            } => defmt::warn!("timeout address={=u8} misses={=u8}", address.raw(), misses),
            MasterEvent::Found { address, .. } => {
                defmt::info!("board found address={=u8}", address.raw())
            }
            MasterEvent::Absent {
                address, misses, ..
            } => defmt::warn!(
                "board absent address={=u8} misses={=u8}",
                address.raw(),
                misses
            ),
            MasterEvent::Back { address, .. } => {
                defmt::info!("board back address={=u8}", address.raw())
            }
            MasterEvent::DiscoveryDone { present, .. } => {
                defmt::info!("discovery done present={=u8}", present)
            }
            MasterEvent::Received { frame, .. } => defmt::info!("received {}", frame),
            MasterEvent::BadFrame { error, .. } => defmt::warn!("bad frame: {}", error),
            MasterEvent::Stray { src, dst, .. } => {
                defmt::warn!("stray frame {=u8}->{=u8}", src.raw(), dst.raw())
            }
            MasterEvent::Polled { .. }
            | MasterEvent::OrderSent { .. }
            | MasterEvent::Timeout { .. } => {}
        }
    }
}

impl IaIo for BusIo {
    fn match_event(&mut self, _at_us: u64, event: MatchEvent) {
        match event {
            MatchEvent::Phase(p) => defmt::info!("match phase phase={=str}", p.name()),
            MatchEvent::Latched(l) => defmt::info!(
                "match latched colour={=str} strategy={=u8} robot={=str}",
                log::colour(l.colour),
                l.strategy,
                log::robot(l.robot)
            ),
            MatchEvent::PoseSent {
                x_mm,
                y_mm,
                theta_mrad,
            } => defmt::info!(
                "match pose x_mm={=i16} y_mm={=i16} theta_mrad={=i16}",
                x_mm,
                y_mm,
                theta_mrad
            ),
            MatchEvent::Started { late_us } => {
                defmt::info!("match started late_us={=u64}", late_us)
            }
            MatchEvent::Action(e) => action(e),
            MatchEvent::OrderLost(_) => defmt::warn!("match order-lost"),
            MatchEvent::Refused {
                from,
                instruction,
                error,
            } => defmt::warn!(
                "match refused from={=u8} instruction={=u8:#04x} error={}",
                from.raw(),
                instruction,
                error
            ),
            MatchEvent::Ended { why, score } => {
                let board = match why {
                    EndReason::BoardLost(a) => a.raw(),
                    _ => 0,
                };
                defmt::info!(
                    "match ended why={=str} board={=u8} score={=u16}",
                    log::end_reason(why),
                    board,
                    score
                )
            }
        }
    }
}

/// A strategy event's line.
fn action(e: Event) {
    match e {
        Event::Selected {
            action,
            value,
            cost_mm,
            step,
        } => defmt::info!(
            "match action action={=u8} name={=str} event=selected value={=i32} cost_mm={=u32} step={=u8}",
            action,
            action_name(action),
            value,
            cost_mm,
            step
        ),
        Event::StepDone { action, step } => defmt::info!(
            "match action action={=u8} name={=str} event=step-done step={=u8}",
            action,
            action_name(action),
            step
        ),
        Event::Done { action, points } => defmt::info!(
            "match action action={=u8} name={=str} event=done points={=u16}",
            action,
            action_name(action),
            points
        ),
        Event::Interrupted {
            action,
            step,
            why,
            retry_ms,
        } => defmt::info!(
            "match action action={=u8} name={=str} event=interrupted step={=u8} why={=str} retry_ms={=u32}",
            action,
            action_name(action),
            step,
            log::interruption(why),
            retry_ms
        ),
        Event::NothingToDo => defmt::info!("match nothing-to-do"),
        Event::MatchEnd { score } => defmt::info!("match strategy-end score={=u16}", score),
    }
}
