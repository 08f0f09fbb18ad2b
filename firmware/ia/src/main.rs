//! The IA (strategy) board: the bus master. It boots, reads its jumpers, then runs
//! `board_logic::master::Master` (the same bus master as the rig's emulated IA) on its bus
//! UART: it discovers which boards are there over the whole address range (the MF boards
//! take their addresses from their own switches; the power board is 0x10), polls every board
//! found once per 10 ms cycle with the protocol's answer window and budget, reports a board
//! absent after 3 missed polls in a row and back when it answers again, and probes one
//! never-seen address every 10 cycles so a board booted late is found. Path finding and
//! strategy come in later capabilities.
//!
//! - The bus UART's RX interrupt only timestamps each byte and queues it;
//! - the idle loop owns the master: it feeds it the queued bytes and polls it continuously
//!   (it never sleeps, so the inter-frame silence and the answer windows are kept to the
//!   µs), and logs what happened through defmt: `answer address=<a> latency_us=<µs>
//!   frames=<n>` for every answered poll (question end to answer start, guest clock),
//!   `timeout`, `board found`, `board absent`, `board back`, `discovery done`, reports
//!   received, and a `bus` line of counters every second.
#![no_std]
#![no_main]

mod io;

// The image's chip and board, which `rig flash` checks before writing it to a board.
bsp::board_id!(bsp::BoardKind::Ia);

#[rtic::app(device = bsp::pac, peripherals = false)]
mod app {
    use board_logic::master::{Master, MasterConfig};
    use bsp::BoardKind;
    use heapless::spsc::Queue;

    use crate::io::{BusIo, BusRx, RX_QUEUE};

    /// The IA board is the bus master; its address is fixed.
    const ADDRESS: u8 = bus_protocol::Address::IA.raw();

    #[shared]
    struct Shared {}

    #[local]
    struct Local {
        rx: BusRx,
        io: BusIo,
        master: Master,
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
        let (bus, _aux, _pwm) = board.into_parts();
        let (tx, mut rx) = bsp::split(bus);
        rx.listen_rx();
        let (producer, consumer) = cx.local.rx_queue.split();
        let master = Master::scanning_all(MasterConfig::DEFAULT);
        defmt::info!("bus master config={}", master.config());
        (
            Shared {},
            Local {
                rx: BusRx {
                    uart: rx,
                    queue: producer,
                },
                io: BusIo::new(tx, consumer),
                master,
            },
        )
    }

    /// The bus RX interrupt: timestamps and queues every byte (the FIFO is drained: QEMU's
    /// PL011 raises the interrupt only on empty → non-empty).
    #[task(binds = BUS_UART, local = [rx], priority = 2)]
    fn bus_rx(cx: bus_rx::Context) {
        cx.local.rx.drain();
    }

    #[idle(local = [io, master])]
    fn idle(cx: idle::Context) -> ! {
        let (io, master) = (cx.local.io, cx.local.master);
        let mut last_stats = bsp::time::now_ms();
        loop {
            while let Some((byte, at_us)) = io.next_byte() {
                master.on_byte(byte, at_us, io);
            }
            let now = bsp::time::now_us();
            master.poll(now, io);
            let now_ms = (now / 1000) as u32;
            if now_ms.wrapping_sub(last_stats) >= 1000 {
                last_stats = now_ms;
                let s = master.stats();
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
            }
        }
    }
}
