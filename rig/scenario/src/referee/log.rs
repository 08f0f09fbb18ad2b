//! The IA board's match log (`match <what> key=value ...`, the words of
//! `board_logic::ia::log`), read from its defmt lines under QEMU or from a native board's
//! lines alike: the action log of the report and the IA's own score and end reason (a
//! cross-check of the referee, never its evidence).
use rig_qemu::LogLine;
use run_format::game::ActionLine;

/// What the IA logged about its match.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct IaAccount {
    /// Its match lines, in order.
    pub lines: Vec<ActionLine>,
    /// The score it claims at the end.
    pub score: Option<u32>,
    /// Why it says the match ended.
    pub end_reason: Option<String>,
}

/// Reads the match lines of `logs`.
pub fn read(logs: &[LogLine]) -> IaAccount {
    let mut out = IaAccount::default();
    for l in logs.iter().filter(|l| l.tag() == "match") {
        let what = l.message.split_whitespace().nth(1).unwrap_or("");
        let field = |k: &str| l.field(k).map(str::to_string);
        let (action, event) = match what {
            "action" => (field("name"), field("event").unwrap_or_default()),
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
