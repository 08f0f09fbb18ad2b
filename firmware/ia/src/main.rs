//! The IA (strategy) board: the robot's brain. It boots, reads its straps, then runs
//! `board_logic::ia::IaBoard` (the same code as the rig's native IA board): the bus master
//! (discovery over the whole address range, a 10 ms poll cycle, absent and returning boards),
//! the match's lifecycle (boards ready → jack inserted, inputs latched → jack pulled → 90 s;
//! the LEDs show the phase), and during the match the strategy and its A* every 100 ms, whose
//! orders go to the MF boards over the bus. Rules in `board_logic::ia`.
//!
//! - The bus UART's RX interrupt only timestamps each byte and queues it;
//! - the idle loop owns the board: it feeds it the queued bytes and the panel's and beacon's
//!   readings, polls it continuously (it never sleeps, so the inter-frame silence and the
//!   answer windows are kept to the µs), drives the LEDs, and logs through defmt what
//!   happened: the bus master's `answer`, `timeout`, `board found/absent/back` lines, the
//!   match log (`match <what> key=value ...`, `specs/ia-log.md`), and every second an `alive`
//!   line of bus counters and a `cpu` line: the strategy ticks' guest time (the re-plan plus
//!   the selection), worst and total, measured here around each tick.
#![no_std]
#![no_main]

mod io;

// The image's chip and board, which `rig flash` checks before writing it to a board.
bsp::board_id!(bsp::BoardKind::Ia);

/// The A* working memory (21.6 KB). On the LPC1769 it lives in the AHB SRAM banks (the 32 KB
/// local SRAM holds the rest and the stack); under QEMU in the one SRAM. Made in place at the
/// idle loop's start (`Planner::init_zeroed`): the value never passes through the stack.
#[cfg_attr(feature = "lpc1769", link_section = ".ahbram")]
static mut PLANNER: core::mem::MaybeUninit<pathfinding::Planner50> =
    core::mem::MaybeUninit::uninit();

#[rtic::app(device = bsp::pac, peripherals = false)]
mod app {
    use board_logic::ia::{IaBoard, IaConfig, Panel};
    use bsp::{BoardKind, Leds, PanelInput, PanelInputs};
    use heapless::spsc::Queue;
    use pathfinding::{Planner50, Point};

    use crate::io::{BusIo, BusRx, RX_QUEUE};

    /// The IA board is the bus master; its address is fixed.
    const ADDRESS: u8 = bus_protocol::Address::IA.raw();

    #[cfg(feature = "qemu")]
    type PanelIn = bsp::PanelLink;
    #[cfg(feature = "qemu")]
    type LedsOut = bsp::LedsLink;
    #[cfg(feature = "qemu")]
    type PanelRx = bsp::PanelLinkRx;
    #[cfg(feature = "lpc1769")]
    type PanelRx = bsp::PanelPinsRx;
    #[cfg(feature = "lpc1769")]
    type PanelIn = bsp::PanelPins;
    #[cfg(feature = "lpc1769")]
    type LedsOut = bsp::LedPins;

    #[shared]
    struct Shared {}

    #[local]
    struct Local {
        rx: BusRx,
        link_rx: PanelRx,
        io: BusIo,
        board: IaBoard,
        panel: PanelIn,
        leds: LedsOut,
    }

    #[init(local = [rx_queue: Queue<(u8, u64), RX_QUEUE> = Queue::new()])]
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
        let (bus, _aux, link_rx, panel, leds) = board.ia_io();
        let (tx, mut rx) = bsp::split(bus);
        rx.listen_rx();
        let (producer, consumer) = cx.local.rx_queue.split();
        let ia = IaBoard::new(IaConfig::DEFAULT);
        defmt::info!("bus master config={}", ia.master().config());
        (
            Shared {},
            Local {
                rx: BusRx {
                    uart: rx,
                    queue: producer,
                },
                link_rx,
                io: BusIo::new(tx, consumer),
                board: ia,
                panel,
                leds,
            },
        )
    }

    /// The bus RX interrupt: timestamps and queues every byte (the FIFO is drained: QEMU's
    /// PL011 raises the interrupt only on empty → non-empty).
    #[task(binds = BUS_UART, local = [rx], priority = 2)]
    fn bus_rx(cx: bus_rx::Context) {
        cx.local.rx.drain();
    }

    /// The inputs' interrupt (QEMU: the I/O link's RX, the panel and the beacon, whose bytes
    /// it queues; LPC1769: the GPIO interrupt, not enabled: the pins are polled).
    #[task(binds = INPUTS, local = [link_rx], priority = 1)]
    fn link_rx(cx: link_rx::Context) {
        cx.local.link_rx.drain();
    }

    #[idle(local = [io, board, panel, leds])]
    fn idle(cx: idle::Context) -> ! {
        let (io, board, panel, leds) = (cx.local.io, cx.local.board, cx.local.panel, cx.local.leds);
        // SAFETY: the only reference to PLANNER, taken once, here.
        let planner =
            Planner50::init_zeroed(unsafe { &mut *core::ptr::addr_of_mut!(crate::PLANNER) });
        let mut last_stats = bsp::time::now_ms();
        let (mut ticks, mut busy_us, mut worst_us) = (0u32, 0u32, 0u32);
        loop {
            while let Some((byte, at_us)) = io.next_byte() {
                board.on_byte(byte, at_us, io);
            }
            while let Some(input) = panel.next() {
                match input {
                    PanelInput::Panel(p) => board.set_panel(Panel::from(p)),
                    PanelInput::Beacon { count, positions } => {
                        let mut seen = [Point::new(0, 0); bsp::panel::MAX_BEACONS];
                        let n = usize::from(count).min(seen.len());
                        for (s, &(x, y)) in seen.iter_mut().zip(positions.iter()).take(n) {
                            *s = Point::new(x.into(), y.into());
                        }
                        board.set_opponents(&seen[..n]);
                    }
                }
            }
            let now = bsp::time::now_us();
            if board.poll(now, planner, io) {
                let took = bsp::time::now_us().wrapping_sub(now) as u32;
                ticks += 1;
                busy_us = busy_us.wrapping_add(took);
                worst_us = worst_us.max(took);
            }
            leds.set(board.leds().0);
            let now_ms = (now / 1000) as u32;
            if now_ms.wrapping_sub(last_stats) >= 1000 {
                last_stats = now_ms;
                let s = board.master().stats();
                defmt::info!(
                    "alive uptime_ms={=u32} bus polls={=u32} answers={=u32} timeouts={=u32} bad_frames={=u32} stray={=u32} cycles={=u32}",
                    now_ms,
                    s.polls,
                    s.answers,
                    s.timeouts,
                    s.bad_frames,
                    s.stray_frames,
                    s.cycles
                );
                if ticks > 0 {
                    defmt::info!(
                        "cpu ticks={=u32} busy_us={=u32} worst_us={=u32}",
                        ticks,
                        busy_us,
                        worst_us
                    );
                    ticks = 0;
                    busy_us = 0;
                }
            }
            // Sleep until the next interrupt unless there is work, or a deadline of the board
            // comes before the next tick could wake it (it then spins up to the deadline).
            bsp::sleep_unless(|| {
                io.pending()
                    || panel.pending()
                    || board
                        .next_deadline_us()
                        .is_some_and(|d| d < bsp::time::now_us() + u64::from(bsp::time::TICK_US))
            });
        }
    }
}
