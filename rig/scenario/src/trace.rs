//! The bus trace: every wire character with its source node and wire times, and every frame
//! decoded from them with the same protocol crate the firmware uses.
use std::sync::{Arc, Mutex};

use bus_hub::{NodeEvent, WireEvent, WireSink};
use bus_protocol::Decoder;

/// Collects wire events for the run's trace (shared with the runner).
#[derive(Clone, Default)]
pub struct Recorder {
    events: Arc<Mutex<Vec<WireEvent>>>,
    node_events: Arc<Mutex<Vec<NodeEvent>>>,
}

impl Recorder {
    /// Everything recorded so far.
    pub fn events(&self) -> Vec<WireEvent> {
        self.events.lock().expect("recorder lock").clone()
    }

    /// Nodes that left the bus.
    pub fn node_events(&self) -> Vec<NodeEvent> {
        self.node_events.lock().expect("recorder lock").clone()
    }
}

impl WireSink for Recorder {
    fn on_wire(&mut self, event: &WireEvent) {
        self.events.lock().expect("recorder lock").push(*event);
    }

    fn on_node_event(&mut self, event: &NodeEvent) {
        self.node_events
            .lock()
            .expect("recorder lock")
            .push(event.clone());
    }
}

/// One wire character of `trace.jsonl` (the run format's).
pub type TraceByte = run_format::WireByte;

/// One decoded frame (or decode error) of `frames.jsonl` (the run format's). `latency_ns` is
/// set by the runner, which pairs questions and answers once (`run_format::exchange`).
pub type TraceFrame = run_format::Frame;

/// Bytes and frames of a whole run.
pub struct Trace {
    /// Every wire character.
    pub bytes: Vec<TraceByte>,
    /// Every decoded frame and decode error, in wire order.
    pub frames: Vec<TraceFrame>,
}

/// The name of node `id` in `names` (`node<id>` when it has none).
fn node_name(names: &[String], id: bus_hub::NodeId) -> String {
    names
        .get(id.0 as usize)
        .cloned()
        .unwrap_or_else(|| format!("node{}", id.0))
}

/// The trace rows of the bus's `events` (no decoding: what `trace.jsonl` holds).
pub fn bytes(events: &[WireEvent], names: &[String]) -> Vec<TraceByte> {
    events
        .iter()
        .map(|e| TraceByte {
            wire: run_format::wire::BUS.into(),
            node: node_name(names, e.node),
            byte: e.byte,
            line: e.line,
            start_ns: e.start_ns,
            end_ns: e.end_ns,
            collided: e.flags.collided(),
        })
        .collect()
}

/// Decodes the bus's `events` per sending node. A silence of the protocol's idle timeout
/// (4 characters) ends a frame in progress, as it does in every receiver.
pub fn decode(events: &[WireEvent], names: &[String], char_ns: u64) -> Trace {
    let name = |id: bus_hub::NodeId| node_name(names, id);
    let bytes = bytes(events, names);
    // Per sending node: its decoder and every event it drove, indexed by stream offset so
    // that a frame's span (as the decoder reports it) maps back to wire times.
    let mut per_node: Vec<(Decoder, Vec<&WireEvent>)> = Vec::new();
    let mut frames = Vec::new();
    for event in events {
        let i = event.node.0 as usize;
        while per_node.len() <= i {
            per_node.push((Decoder::new(), Vec::new()));
        }
        let node = name(event.node);
        let (decoder, sent) = &mut per_node[i];
        if let Some(last) = sent.last() {
            let idle_ns = u64::from(bus_protocol::timing::IDLE_TIMEOUT_CHARS) * char_ns;
            if event.start_ns.saturating_sub(last.end_ns) > idle_ns {
                let first = decoder.idle();
                drain(first, decoder, sent, &node, &mut frames);
            }
        }
        sent.push(event);
        let first = decoder.push(event.line);
        drain(first, decoder, sent, &node, &mut frames);
    }
    for (i, (decoder, sent)) in per_node.iter_mut().enumerate() {
        let node = name(bus_hub::NodeId(i as u16));
        let first = decoder.idle();
        drain(first, decoder, sent, &node, &mut frames);
    }
    frames.sort_by_key(|f| f.start_ns);
    Trace { bytes, frames }
}

/// Records `first` and every further event the decoder reveals after it.
fn drain(
    first: Option<Result<bus_protocol::Frame, bus_protocol::DecodeError>>,
    decoder: &mut Decoder,
    sent: &[&WireEvent],
    node: &str,
    frames: &mut Vec<TraceFrame>,
) {
    let mut next = first;
    while let Some(result) = next {
        frames.push(frame_of(result, decoder.last_span(), sent, node));
        next = decoder.poll();
    }
}

fn frame_of(
    result: Result<bus_protocol::Frame, bus_protocol::DecodeError>,
    span: bus_protocol::Span,
    sent: &[&WireEvent],
    node: &str,
) -> TraceFrame {
    let at = |offset: u64| sent.get(offset as usize).or(sent.last());
    let start_ns = at(span.start).map_or(0, |e| e.start_ns);
    let end_ns = at(span.end().saturating_sub(1)).map_or(0, |e| e.end_ns);
    let bytes: Vec<u8> = sent
        .get(span.start as usize..span.end() as usize)
        .map_or_else(Vec::new, |s| s.iter().map(|e| e.line).collect());
    match result {
        Ok(frame) => TraceFrame {
            wire: run_format::wire::BUS.into(),
            node: node.to_string(),
            start_ns,
            end_ns,
            src: Some(frame.src.raw()),
            dst: Some(frame.dst.raw()),
            text: frame.message.to_string(),
            error: false,
            bytes,
            latency_ns: None,
        },
        Err(e) => TraceFrame {
            wire: run_format::wire::BUS.into(),
            node: node.to_string(),
            start_ns,
            end_ns,
            src: None,
            dst: None,
            text: e.to_string(),
            error: true,
            bytes,
            latency_ns: None,
        },
    }
}

/// The decoded frame sequence, each answer with its latency on the wire (whole µs: a latency
/// change changes the golden trace) and repeated identical exchanges collapsed, so that it is
/// stable from run to run: the golden trace.
pub fn golden(frames: &[TraceFrame]) -> String {
    let lines: Vec<String> = frames
        .iter()
        .map(|f| {
            let lat = f.latency_ns.map_or(String::new(), |l| {
                format!("  (+{:.0} µs)", run_format::clock::us(l))
            });
            match (f.src, f.dst) {
                (Some(s), Some(d)) => format!("{} {s:#04x}->{d:#04x} {}{lat}", f.node, f.text),
                _ => format!("{} ERROR {}", f.node, f.text),
            }
        })
        .collect();
    // Collapse runs of a repeated block (e.g. the poll cycle) of up to 16 lines.
    let mut out: Vec<String> = Vec::new();
    let mut i = 0;
    while i < lines.len() {
        let mut collapsed = false;
        for block in 1..=16 {
            let mut reps = 1;
            while i + (reps + 1) * block <= lines.len()
                && lines[i..i + block] == lines[i + reps * block..i + (reps + 1) * block]
            {
                reps += 1;
            }
            if reps > 1 {
                out.extend(lines[i..i + block].iter().cloned());
                let what = if block == 1 {
                    "the line above".to_string()
                } else {
                    format!("the {block} lines above")
                };
                out.push(format!("  ({what}: {reps} times in all)"));
                i += reps * block;
                collapsed = true;
                break;
            }
        }
        if !collapsed {
            out.push(lines[i].clone());
            i += 1;
        }
    }
    out.join("\n")
}
