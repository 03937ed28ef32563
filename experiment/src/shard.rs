//! Sharding a study over independent jobs (a Slurm job array, a Kubernetes Job): shard K of N
//! flies exactly the seeds `s` with `s mod N = K − 1`, every configuration and protocol of
//! them, so that a seed's trim and its paired runs stay together and the shards of a study are
//! disjoint and cover it. `beeline experiment merge` puts the shards back together.

use serde::{Deserialize, Serialize};

/// Shard `index` (1-based) of `count`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Shard {
    /// Which shard, 1..=`count`.
    pub index: u64,
    /// How many shards.
    pub count: u64,
}

impl Default for Shard {
    fn default() -> Self {
        Self::WHOLE
    }
}

/// Why a shard specification was refused.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum ShardError {
    /// Not of the form `K/N`.
    #[error("a shard is written K/N (e.g. 3/8), got {0:?}")]
    Syntax(String),
    /// K outside 1..=N, or N = 0.
    #[error("shard {index}/{count}: K must be between 1 and N, and N at least 1")]
    OutOfRange {
        /// K.
        index: u64,
        /// N.
        count: u64,
    },
}

impl Shard {
    /// The whole study (shard 1 of 1).
    pub const WHOLE: Self = Self { index: 1, count: 1 };

    /// Parses `K/N`, e.g. `3/8`.
    ///
    /// # Errors
    /// [`ShardError`] when the text is not `K/N` with 1 ≤ K ≤ N.
    pub fn parse(text: &str) -> Result<Self, ShardError> {
        let (k, n) = text
            .split_once('/')
            .ok_or_else(|| ShardError::Syntax(text.to_owned()))?;
        let parse = |s: &str| {
            s.trim()
                .parse::<u64>()
                .map_err(|_| ShardError::Syntax(text.to_owned()))
        };
        let (index, count) = (parse(k)?, parse(n)?);
        if count == 0 || index == 0 || index > count {
            return Err(ShardError::OutOfRange { index, count });
        }
        Ok(Self { index, count })
    }

    /// True when this shard flies `seed`.
    #[must_use]
    pub fn contains(&self, seed: u64) -> bool {
        seed % self.count == self.index - 1
    }

    /// True for the whole study.
    #[must_use]
    pub fn is_whole(&self) -> bool {
        self.count == 1
    }
}

impl std::fmt::Display for Shard {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}/{}", self.index, self.count)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_shards_of_a_study_are_disjoint_and_cover_every_seed() {
        let shards: Vec<Shard> = (1..=4).map(|k| Shard { index: k, count: 4 }).collect();
        for seed in 0..1000 {
            assert_eq!(shards.iter().filter(|s| s.contains(seed)).count(), 1);
        }
        assert!(Shard::WHOLE.contains(12345));
    }

    #[test]
    fn a_shard_is_k_of_n_and_anything_else_is_refused_by_what_is_wrong() {
        assert_eq!(Shard::parse("3/8"), Ok(Shard { index: 3, count: 8 }));
        assert!(matches!(Shard::parse("3"), Err(ShardError::Syntax(_))));
        assert!(matches!(Shard::parse("a/8"), Err(ShardError::Syntax(_))));
        assert_eq!(
            Shard::parse("9/8"),
            Err(ShardError::OutOfRange { index: 9, count: 8 })
        );
        assert!(Shard::parse("0/8").is_err() && Shard::parse("1/0").is_err());
    }
}
