//! `--shard K/N`: which slice of a sweep's seeds one machine runs.
use std::fmt;
use std::str::FromStr;

/// Slice `k` (1-based) of `n`: the seeds `s` with `s % n == k - 1`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct Shard {
    /// This slice, `1..=n`.
    pub k: u32,
    /// How many slices.
    pub n: u32,
}

/// Why a `--shard` value is refused.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum ShardError {
    /// Not `K/N` with two whole numbers.
    #[error(
        "--shard {0:?}: write it K/N, two whole numbers (e.g. 2/4: the second of four slices)"
    )]
    Syntax(String),
    /// `N` is 0.
    #[error("--shard {0:?}: N, the number of slices, must be at least 1")]
    NoSlices(String),
    /// `K` outside `1..=N`.
    #[error("--shard {text:?}: K must be 1 to {n} (slices count from 1)")]
    OutOfRange {
        /// What was given.
        text: String,
        /// The number of slices.
        n: u32,
    },
}

impl Shard {
    /// The whole sweep.
    pub const ALL: Shard = Shard { k: 1, n: 1 };

    /// Whether `seed` is in this slice.
    pub fn has(&self, seed: u64) -> bool {
        seed % u64::from(self.n) == u64::from(self.k - 1)
    }
}

impl FromStr for Shard {
    type Err = ShardError;

    fn from_str(text: &str) -> Result<Shard, ShardError> {
        let syntax = || ShardError::Syntax(text.to_string());
        let (k, n) = text.split_once('/').ok_or_else(syntax)?;
        let k: u32 = k.trim().parse().map_err(|_| syntax())?;
        let n: u32 = n.trim().parse().map_err(|_| syntax())?;
        if n == 0 {
            return Err(ShardError::NoSlices(text.to_string()));
        }
        if !(1..=n).contains(&k) {
            return Err(ShardError::OutOfRange {
                text: text.to_string(),
                n,
            });
        }
        Ok(Shard { k, n })
    }
}

impl fmt::Display for Shard {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}/{}", self.k, self.n)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn slices_partition_the_seeds() {
        let shards: Vec<Shard> = (1..=3).map(|k| format!("{k}/3").parse().unwrap()).collect();
        for seed in 0..30 {
            assert_eq!(shards.iter().filter(|s| s.has(seed)).count(), 1, "{seed}");
        }
        assert!(Shard::ALL.has(12345));
        assert_eq!(shards[1].to_string(), "2/3");
    }

    #[test]
    fn bad_shards_name_the_field_and_the_rule() {
        let e = |t: &str| t.parse::<Shard>().unwrap_err().to_string();
        assert!(e("3/2").contains("K must be 1 to 2"), "{}", e("3/2"));
        assert!(e("0/4").contains("K must be 1 to 4"), "{}", e("0/4"));
        assert!(e("1/0").contains("at least 1"));
        assert!(e("a/4").contains("write it K/N"));
        assert!(e("2").contains("--shard \"2\""));
    }
}
