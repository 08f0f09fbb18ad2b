//! Latency statistics: the one median (and percentile) every report uses.
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

use crate::Clock;

/// The value at percentile `p` (0 < p ≤ 1) of `sorted` by nearest rank: the smallest sample
/// with at least `p` of the samples at or below it. The median is `nearest_rank(s, 0.5)`:
/// for an even count, the lower of the two middle samples (a sample that was measured, never
/// an average of two).
pub fn nearest_rank(sorted: &[u64], p: f64) -> Option<u64> {
    let n = sorted.len();
    if n == 0 {
        return None;
    }
    let rank = ((p * n as f64).ceil() as usize).clamp(1, n);
    Some(sorted[rank - 1])
}

/// The median of `samples` (any order), by [`nearest_rank`].
pub fn median(samples: &[u64]) -> Option<u64> {
    let mut s = samples.to_vec();
    s.sort_unstable();
    nearest_rank(&s, 0.5)
}

/// Answer latency of one node: count and distribution, on a named clock.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
pub struct Latency {
    /// The clock: `virtual` or `host` (measured on the wire, from the end of the question's
    /// last stop bit to the start of the answer's first start bit) or `guest` (the board's
    /// own timer, between two instructions of its RX handler).
    pub clock: Clock,
    /// Question/answer pairs.
    pub count: usize,
    /// Smallest, ns.
    pub min_ns: u64,
    /// Median (nearest rank), ns.
    pub median_ns: u64,
    /// 99th percentile (nearest rank), ns.
    pub p99_ns: u64,
    /// Largest, ns.
    pub max_ns: u64,
}

impl Latency {
    /// The statistics of `samples` (ns) on `clock`; `None` when there are none.
    pub fn of(clock: Clock, mut samples: Vec<u64>) -> Option<Latency> {
        samples.sort_unstable();
        Some(Latency {
            clock,
            count: samples.len(),
            min_ns: *samples.first()?,
            median_ns: nearest_rank(&samples, 0.5)?,
            p99_ns: nearest_rank(&samples, 0.99)?,
            max_ns: *samples.last()?,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn statistics_by_nearest_rank() {
        let l = Latency::of(Clock::Virtual, vec![30, 10, 20]).unwrap();
        assert_eq!(
            (l.count, l.min_ns, l.median_ns, l.p99_ns, l.max_ns),
            (3, 10, 20, 30, 30)
        );
        let many: Vec<u64> = (1..=200).collect();
        let l = Latency::of(Clock::Guest, many).unwrap();
        assert_eq!((l.median_ns, l.p99_ns), (100, 198));
        assert!(Latency::of(Clock::Guest, vec![]).is_none());
        // An even count: the lower middle sample, never an average.
        assert_eq!(median(&[4, 1, 3, 2]), Some(2));
        assert_eq!(median(&[]), None);
    }
}
