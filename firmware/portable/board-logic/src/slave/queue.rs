//! The reports a slave board queues for the IA, and the answer to a `Poll` that empties them.

use bus_protocol::{Address, Frame, Message, NothingToSend, MAX_FRAME};
use heapless::Deque;

use super::{push_frame, Answer, SlaveStats, NOTHING_TO_SEND_LEN};

/// A report a board queues: the message it becomes on the bus.
pub trait ToMessage {
    /// The message sent to the IA.
    fn message(&self) -> Message;
}

/// Up to `N` reports, oldest first; when full, new reports are dropped and counted.
#[derive(Debug, Clone)]
pub struct ReportQueue<R, const N: usize> {
    reports: Deque<R, N>,
}

impl<R: ToMessage + Clone, const N: usize> Default for ReportQueue<R, N> {
    fn default() -> Self {
        Self::new()
    }
}

impl<R: ToMessage + Clone, const N: usize> ReportQueue<R, N> {
    /// An empty queue.
    pub const fn new() -> Self {
        ReportQueue {
            reports: Deque::new(),
        }
    }

    /// Queues `report`; counts it into `stats.reports_dropped` when the queue is full.
    pub fn push(&mut self, report: R, stats: &mut SlaveStats) {
        if self.reports.push_back(report).is_err() {
            stats.reports_dropped = stats.reports_dropped.wrapping_add(1);
        }
    }

    /// Number of reports waiting.
    pub fn len(&self) -> usize {
        self.reports.len()
    }

    /// `true` when no report waits.
    pub fn is_empty(&self) -> bool {
        self.reports.is_empty()
    }

    /// The reports, oldest first.
    pub fn iter(&self) -> impl Iterator<Item = &R> {
        self.reports.iter()
    }

    /// The answer of the board at `me` to a `Poll` with `budget`: up to `budget` reports
    /// (oldest first, removed when sent), then `NothingToSend` if the queue emptied before the
    /// budget was used. A budget of 0 counts as 1, above `MAX_POLL_BUDGET` as
    /// `MAX_POLL_BUDGET`; the whole answer is at most [`MAX_FRAME`] bytes and reports that do
    /// not fit stay queued.
    pub fn poll_answer(&mut self, me: Address, budget: u8, stats: &mut SlaveStats) -> Answer {
        let budget = budget.clamp(1, bus_protocol::timing::MAX_POLL_BUDGET);
        let mut answer = Answer::new();
        let mut sent = 0u8;
        while sent < budget {
            let Some(report) = self.reports.front() else {
                break;
            };
            let mut buf = [0u8; MAX_FRAME];
            let Ok(n) = Frame::new(me, Address::IA, report.message()).encode(&mut buf) else {
                // Cannot happen (reports are small); never block the queue on it.
                self.reports.pop_front();
                stats.reports_dropped = stats.reports_dropped.wrapping_add(1);
                continue;
            };
            // Keep room for the closing NothingToSend.
            if answer.len() + n + NOTHING_TO_SEND_LEN > MAX_FRAME {
                break;
            }
            let _ = answer.extend_from_slice(buf.get(..n).unwrap_or(&[]));
            self.reports.pop_front();
            sent += 1;
        }
        if sent < budget && self.reports.is_empty() {
            push_frame(&mut answer, me, &NothingToSend {}.into());
        }
        stats.polls_answered = stats.polls_answered.wrapping_add(1);
        answer
    }
}
