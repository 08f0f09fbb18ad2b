//! A native IA board (see [`super`] for what every native board does): the IA image's own bus
//! master (`board_logic::master::Master::scanning_all` with `MasterConfig::DEFAULT`, as
//! `firmware/ia` runs it) on the rig's virtual clock. As in the image, each bus byte reaches
//! the master at the end of its stop bit and the master is polled then and at each of its
//! deadlines (the image's idle loop polls it without pause); what it sends goes on the wire
//! the declared delay after (the image's loop latency, which a native board cannot count).
//! The IA image runs no strategy yet, so neither does this board.
use board_logic::master::{Master, MasterConfig, MasterEvent, MasterIo};
use io_link::BoardKind;
use run_format::report::ClockFigures;

use super::{Native, Shell};

/// The bytes the master sends during one call.
#[derive(Default)]
struct Out {
    bytes: Vec<u8>,
}

impl MasterIo for Out {
    fn send(&mut self, bytes: &[u8]) {
        self.bytes.extend_from_slice(bytes);
    }

    fn event(&mut self, _event: MasterEvent) {}
}

/// A native IA board.
pub struct NativeIa {
    shell: Shell,
    master: Master,
}

impl NativeIa {
    /// The IA board (address 0: the spec checked it), sending `delay_ns` after each cause; its
    /// bus at `bus_baud`, its link at `aux_baud`.
    pub fn new(name: &str, delay_ns: u64, bus_baud: u32, aux_baud: u32) -> NativeIa {
        NativeIa {
            shell: Shell::new(
                name,
                BoardKind::Ia,
                bus_protocol::Address::IA.raw(),
                delay_ns,
                bus_baud,
                aux_baud,
            ),
            master: Master::scanning_all(MasterConfig::DEFAULT),
        }
    }

    /// Polls the master at `t_ns`; what it sends leaves the declared delay later.
    fn poll_at(&mut self, t_ns: u64) {
        let mut out = Out::default();
        self.master.poll(t_ns / 1000, &mut out);
        self.send(t_ns, &out.bytes);
    }

    fn send(&mut self, t_ns: u64, bytes: &[u8]) {
        if !bytes.is_empty() {
            let at = t_ns + self.shell.answer_delay_ns;
            self.shell.send_bus(at, bytes);
        }
    }
}

impl Native for NativeIa {
    fn shell(&self) -> &Shell {
        &self.shell
    }

    fn shell_mut(&mut self) -> &mut Shell {
        &mut self.shell
    }

    fn deliver(&mut self, figures: &mut ClockFigures) {
        let bytes = self.shell.take_bus(figures);
        for (byte, end_ns) in bytes {
            let mut out = Out::default();
            // The image stamps a byte when its RX interrupt takes it: at the stop bit's end.
            self.master.on_byte(byte, end_ns.div_ceil(1000), &mut out);
            self.send(end_ns, &out.bytes);
            self.poll_at(end_ns);
        }
        let _ = self.shell.deliver_link(figures);
    }

    fn run_to(&mut self, t_ns: u64) {
        // Each deadline due by `t_ns`; a deadline in the past (a byte just handled) is now.
        let mut last = None;
        while let Some(d) = self.master.next_deadline_us() {
            let d_ns = (d * 1000).max(self.shell.now_ns);
            if d_ns > t_ns || last == Some(d) {
                break;
            }
            last = Some(d);
            self.poll_at(d_ns);
        }
    }
}
