//! The IA board's match log (`match <what> key=value ...`, the words of
//! `board_logic::ia::log`), read from its defmt lines under QEMU or from a native board's
//! lines alike: the action log of the report and the IA's own score and end reason (a
//! cross-check of the referee, never its evidence).
use rig_qemu::LogLine;
use run_format::game::{ActionLine, IaCpu};

/// What the IA logged about its match.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct IaAccount {
    /// Its match lines, in order.
    pub lines: Vec<ActionLine>,
    /// The score it claims at the end.
    pub score: Option<u32>,
    /// Why it says the match ended.
    pub end_reason: Option<String>,
    /// Its `cpu` lines, summed.
    pub cpu: Option<IaCpu>,
}

/// Reads the match lines of `logs`.
pub fn read(logs: &[LogLine]) -> IaAccount {
    let mut out = IaAccount::default();
    let (mut seconds, mut busy_us, mut ticks, mut worst_us, mut busiest) =
        (0u64, 0u64, 0u64, 0u64, 0u64);
    for l in logs.iter().filter(|l| l.tag() == "cpu") {
        let n = |k: &str| l.field(k).and_then(|v| v.parse::<u64>().ok()).unwrap_or(0);
        seconds += 1;
        busy_us += n("busy_us");
        ticks += n("ticks");
        worst_us = worst_us.max(n("worst_us"));
        busiest = busiest.max(n("busy_us"));
    }
    if seconds > 0 {
        out.cpu = Some(IaCpu {
            ticks,
            worst_tick_ns: worst_us * 1000,
            // Each line covers one second of the board's clock.
            busiest_share_pct: busiest as f64 / 1e4,
            mean_share_pct: busy_us as f64 / (seconds as f64 * 1e4),
        });
    }
    for l in logs.iter().filter(|l| l.tag() == "match") {
        let what = l.message.split_whitespace().nth(1).unwrap_or("");
        let field = |k: &str| l.field(k).map(str::to_string);
        let (action, event) = match what {
            // The image's lines carry `event=...` as literal text, not a parameter.
            "action" => (
                field("name"),
                field("event")
                    .or_else(|| {
                        l.message
                            .split_whitespace()
                            .find_map(|w| w.strip_prefix("event="))
                            .map(str::to_string)
                    })
                    .unwrap_or_default(),
            ),
            other => (None, other.to_string()),
        };
        if what == "ended" {
            out.score = l.field("score").and_then(|s| s.parse().ok());
            out.end_reason = match (l.field("why"), l.field("board")) {
                (Some("board-lost"), Some(b)) => Some(format!("board-lost (board {b})")),
                (why, _) => why.map(str::to_string),
            };
        }
        let detail = l
            .fields
            .iter()
            .filter(|(k, _)| !matches!(k.as_str(), "name" | "event" | "action"))
            .map(|(k, v)| format!("{k}={v}"))
            .collect::<Vec<_>>()
            .join(" ");
        out.lines.push(ActionLine {
            t_ns: l.guest_us.unwrap_or(0) * 1000,
            action,
            event,
            detail,
        });
    }
    out
}
