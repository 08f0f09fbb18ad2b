//! A native IA board (see [`super`] for what every native board does): the IA image's own
//! brain (`board_logic::ia::IaBoard` with `IaConfig::DEFAULT`, as `firmware/ia` runs it: the
//! bus master, the match's lifecycle, the strategy and its A*) on the rig's virtual clock. As
//! in the image, each bus byte reaches it at the end of its stop bit and it is polled then, at
//! each link message and at each of its deadlines (the image's idle loop polls it without
//! pause); what it sends goes on the wire the declared delay after (the image's loop latency,
//! which a native board cannot count).
//!
//! Its I/O link: the panel (`Panel`) and the beacon (`Beacon`) from the rig, its LEDs
//! (`Leds`) to the rig once it has its straps, then at each change. Its match log is kept as
//! the image's defmt lines would read (`match <what> key=value ...`, the words of
//! `board_logic::ia::log`), so the report reads both alike.
use board_logic::ia::{log, IaBoard, IaConfig, IaIo, MatchEvent, Panel};
use board_logic::master::{MasterEvent, MasterIo};
use io_link::{BoardKind, FromBoard, ToBoard};
use pathfinding::{Planner50, Point};
use rig_qemu::{LineSource, LogLevel, LogLine};
use run_format::report::ClockFigures;

use super::{Native, Shell};

/// What the board sends and logs during one call.
#[derive(Default)]
struct Out {
    bytes: Vec<u8>,
    events: Vec<(u64, MatchEvent)>,
}

impl MasterIo for Out {
    fn send(&mut self, bytes: &[u8]) {
        self.bytes.extend_from_slice(bytes);
    }

    fn event(&mut self, _event: MasterEvent) {}
}

impl IaIo for Out {
    fn match_event(&mut self, at_us: u64, event: MatchEvent) {
        self.events.push((at_us, event));
    }
}

/// A native IA board.
pub struct NativeIa {
    shell: Shell,
    board: IaBoard,
    planner: Box<Planner50>,
    booted: bool,
    leds: Option<u8>,
    logs: Vec<LogLine>,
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
            board: IaBoard::new(IaConfig::DEFAULT),
            planner: Box::new(Planner50::new()),
            booted: false,
            leds: None,
            logs: Vec::new(),
        }
    }

    /// Polls the board at `t_ns`; what it sends leaves the declared delay later.
    fn poll_at(&mut self, t_ns: u64) {
        let mut out = Out::default();
        self.board.poll(t_ns / 1000, &mut self.planner, &mut out);
        self.emit(t_ns, out);
    }

    fn emit(&mut self, t_ns: u64, out: Out) {
        let at = t_ns + self.shell.answer_delay_ns;
        if !out.bytes.is_empty() {
            self.shell.send_bus(at, &out.bytes);
        }
        for (t_us, e) in out.events {
            let line = self.line(t_us, &e);
            self.logs.push(line);
        }
        let leds = self.board.leds().0;
        if self.booted && self.leds != Some(leds) {
            self.leds = Some(leds);
            self.shell.link_send(at, &FromBoard::Leds { bits: leds });
        }
    }

    /// `e` as the image's defmt line reads.
    fn line(&self, t_us: u64, e: &MatchEvent) -> LogLine {
        let mut fields: Vec<(&str, String)> = Vec::new();
        let what = match *e {
            MatchEvent::Phase(p) => {
                fields.push(("phase", p.name().into()));
                "phase"
            }
            MatchEvent::Latched(l) => {
                fields.push(("colour", log::colour(l.colour).into()));
                fields.push(("strategy", l.strategy.to_string()));
                fields.push(("robot", log::robot(l.robot).into()));
                "latched"
            }
            MatchEvent::PoseSent {
                x_mm,
                y_mm,
                theta_mrad,
            } => {
                fields.push(("x_mm", x_mm.to_string()));
                fields.push(("y_mm", y_mm.to_string()));
                fields.push(("theta_mrad", theta_mrad.to_string()));
                "pose"
            }
            MatchEvent::Started { late_us } => {
                fields.push(("late_us", late_us.to_string()));
                "started"
            }
            MatchEvent::Action(a) => match log::action_event(&a) {
                Some((action, event)) => {
                    fields.push(("action", action.to_string()));
                    fields.push(("name", self.board.action_name(action).into()));
                    fields.push(("event", event.into()));
                    match a {
                        strategy::Event::Selected {
                            value,
                            cost_mm,
                            step,
                            ..
                        } => {
                            fields.push(("value", value.to_string()));
                            fields.push(("cost_mm", cost_mm.to_string()));
                            fields.push(("step", step.to_string()));
                        }
                        strategy::Event::StepDone { step, .. } => {
                            fields.push(("step", step.to_string()))
                        }
                        strategy::Event::Done { points, .. } => {
                            fields.push(("points", points.to_string()))
                        }
                        strategy::Event::Interrupted {
                            step,
                            why,
                            retry_ms,
                            ..
                        } => {
                            fields.push(("step", step.to_string()));
                            fields.push(("why", log::interruption(why).into()));
                            fields.push(("retry_ms", retry_ms.to_string()));
                        }
                        _ => {}
                    }
                    "action"
                }
                None => match a {
                    strategy::Event::MatchEnd { score } => {
                        fields.push(("score", score.to_string()));
                        "strategy-end"
                    }
                    _ => "nothing-to-do",
                },
            },
            MatchEvent::OrderLost(_) => "order-lost",
            MatchEvent::Refused {
                from,
                instruction,
                error,
            } => {
                fields.push(("from", from.raw().to_string()));
                fields.push(("instruction", format!("{instruction:#04x}")));
                fields.push(("error", format!("{error:?}")));
                "refused"
            }
            MatchEvent::Ended { why, score } => {
                fields.push(("why", log::end_reason(why).into()));
                let board = match why {
                    board_logic::ia::EndReason::BoardLost(a) => a.raw(),
                    _ => 0,
                };
                fields.push(("board", board.to_string()));
                fields.push(("score", score.to_string()));
                "ended"
            }
        };
        log_line(t_us, &format!("match {what}"), fields)
    }
}

/// A log line `<head> key=value ...` at `t_us`, its values as fields.
fn log_line(t_us: u64, head: &str, fields: Vec<(&str, String)>) -> LogLine {
    let text: String = fields.iter().map(|(k, v)| format!(" {k}={v}")).collect();
    LogLine {
        host_us: 0,
        guest_us: Some(t_us),
        level: Some(LogLevel::Info),
        message: format!("{head}{text}"),
        module: Some("ia".into()),
        source: LineSource::Firmware,
        fields: fields
            .into_iter()
            .map(|(k, v)| (k.to_string(), v))
            .collect(),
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
            self.board.on_byte(byte, end_ns.div_ceil(1000), &mut out);
            self.emit(end_ns, out);
            self.poll_at(end_ns);
        }
        for (msg, end_ns) in self.shell.deliver_link(figures) {
            match msg {
                ToBoard::Straps(_) => {
                    self.booted = true;
                    // The image's boot line.
                    self.logs.push(log_line(
                        end_ns / 1000,
                        "boot",
                        vec![
                            ("board", BoardKind::Ia.name().into()),
                            ("address", "0".into()),
                            ("version", env!("CARGO_PKG_VERSION").into()),
                            ("chip", "native".into()),
                        ],
                    ));
                }
                ToBoard::Panel(p) => self.board.set_panel(Panel::from(p)),
                ToBoard::Beacon { count, positions } => {
                    let seen: Vec<Point> = positions
                        .iter()
                        .take(usize::from(count))
                        .map(|&(x, y)| Point::new(x.into(), y.into()))
                        .collect();
                    self.board.set_opponents(&seen);
                }
                _ => {}
            }
            self.poll_at(end_ns);
        }
    }

    fn next_event(&self) -> u64 {
        self.board
            .next_deadline_us()
            .map_or(u64::MAX, |d| (d * 1000).max(self.shell.now_ns))
    }

    fn run_to(&mut self, t_ns: u64) {
        // Each deadline due by `t_ns`; a deadline in the past (a byte just handled) is now.
        let mut last = None;
        while let Some(d) = self.board.next_deadline_us() {
            let d_ns = (d * 1000).max(self.shell.now_ns);
            if d_ns > t_ns || last == Some(d) {
                break;
            }
            last = Some(d);
            self.poll_at(d_ns);
        }
    }

    fn logs(&mut self) -> Option<Vec<LogLine>> {
        Some(std::mem::take(&mut self.logs))
    }
}
