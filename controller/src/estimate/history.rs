//! Fixed-capacity ring buffer of past nominal states and inputs for replay latency compensation
//! (SPEC §4.2, option a). An array, never a heap allocation; serialised as the sequence of its
//! valid entries, oldest first, so a snapshot of the filter resumes exactly.
//!
//! A snapshot holds no covariance: the filter keeps a single covariance at its fusion horizon
//! and propagates it forward through these steps (see [`super::mekf`]), so an entry of the
//! body-rate filter is 11 numbers (q̂, ω̂, τ, dt) instead of 47.

use std::fmt;
use std::marker::PhantomData;

use serde::de::{self, DeserializeOwned, SeqAccess, Visitor};
use serde::ser::SerializeSeq;
use serde::{Deserialize, Deserializer, Serialize, Serializer};

use crate::math::{Quat, Vec3};

/// Ticks of history kept for replay: 64 × 0.5 ms = 32 ms at the 2 kHz control rate.
pub const HISTORY_CAPACITY: usize = 64;

/// The nominal state before one prediction step, and the step that followed it.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub(crate) struct Snapshot<I> {
    /// Nominal attitude `q̂ = q_NB` at the start of the step.
    pub attitude: Quat,
    /// Nominal body rate `ω̂` at the start of the step, rad/s (the step's linearisation point).
    pub rate_rad_s: Vec3,
    /// Input applied during the step.
    pub input: I,
    /// Length of the step, s.
    pub dt_s: f64,
}

impl<I: Default> Default for Snapshot<I> {
    fn default() -> Self {
        Self {
            attitude: Quat::identity(),
            rate_rad_s: Vec3::zeros(),
            input: I::default(),
            dt_s: 0.0,
        }
    }
}

/// Ring buffer of the last [`HISTORY_CAPACITY`] snapshots; index 0 of `back` is the newest.
#[derive(Clone)]
pub(crate) struct History<I> {
    entries: [Snapshot<I>; HISTORY_CAPACITY],
    /// Slot the next push writes.
    head: usize,
    len: usize,
}

impl<I: Copy + Default> Default for History<I> {
    fn default() -> Self {
        Self {
            entries: [Snapshot::default(); HISTORY_CAPACITY],
            head: 0,
            len: 0,
        }
    }
}

/// Equal when the valid entries are equal, oldest to newest (slot layout is irrelevant).
impl<I: Copy + PartialEq> PartialEq for History<I> {
    fn eq(&self, other: &Self) -> bool {
        self.len == other.len && (0..self.len).all(|k| self.back(k) == other.back(k))
    }
}

impl<I> fmt::Debug for History<I> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("History")
            .field("len", &self.len)
            .finish_non_exhaustive()
    }
}

impl<I: Copy> History<I> {
    /// Number of valid snapshots.
    pub fn len(&self) -> usize {
        self.len
    }

    /// Forgets every snapshot.
    pub fn clear(&mut self) {
        self.len = 0;
        self.head = 0;
    }

    /// Appends `s` as the newest snapshot, dropping the oldest when full.
    pub fn push(&mut self, s: Snapshot<I>) {
        self.entries[self.head] = s;
        self.head = (self.head + 1) % HISTORY_CAPACITY;
        self.len = (self.len + 1).min(HISTORY_CAPACITY);
    }

    fn slot(&self, back: usize) -> usize {
        debug_assert!(back < self.len);
        (self.head + HISTORY_CAPACITY - 1 - back) % HISTORY_CAPACITY
    }

    /// The snapshot `back` steps before the newest (0 = newest); `back < len()`.
    pub fn back(&self, back: usize) -> &Snapshot<I> {
        &self.entries[self.slot(back)]
    }

    /// Mutable access to the snapshot `back` steps before the newest; `back < len()`.
    pub fn back_mut(&mut self, back: usize) -> &mut Snapshot<I> {
        let slot = self.slot(back);
        &mut self.entries[slot]
    }
}

impl<I: Copy + Serialize> Serialize for History<I> {
    fn serialize<S: Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        let mut seq = serializer.serialize_seq(Some(self.len))?;
        for back in (0..self.len).rev() {
            seq.serialize_element(self.back(back))?;
        }
        seq.end()
    }
}

struct HistoryVisitor<I>(PhantomData<I>);

impl<'de, I: Copy + Default + DeserializeOwned> Visitor<'de> for HistoryVisitor<I> {
    type Value = History<I>;

    fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "a sequence of at most {HISTORY_CAPACITY} filter snapshots"
        )
    }

    fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<History<I>, A::Error> {
        let mut history = History::default();
        while let Some(s) = seq.next_element::<Snapshot<I>>()? {
            if history.len == HISTORY_CAPACITY {
                return Err(de::Error::invalid_length(HISTORY_CAPACITY + 1, &self));
            }
            history.push(s);
        }
        Ok(history)
    }
}

impl<'de, I: Copy + Default + DeserializeOwned> Deserialize<'de> for History<I> {
    fn deserialize<D: Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        deserializer.deserialize_seq(HistoryVisitor(PhantomData))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn snap(dt_s: f64) -> Snapshot<Vec3> {
        Snapshot {
            dt_s,
            ..Snapshot::default()
        }
    }

    #[test]
    fn newest_is_back_zero_and_oldest_is_dropped_when_full() {
        let mut h = History::<Vec3>::default();
        for i in 0..HISTORY_CAPACITY + 3 {
            h.push(snap(i as f64));
        }
        assert_eq!(h.len(), HISTORY_CAPACITY);
        assert!((h.back(0).dt_s - (HISTORY_CAPACITY + 2) as f64).abs() < 1e-12);
        assert!((h.back(HISTORY_CAPACITY - 1).dt_s - 3.0).abs() < 1e-12);
    }

    #[test]
    fn serde_round_trip_keeps_order_and_length() {
        let mut h = History::<Vec3>::default();
        for i in 0..HISTORY_CAPACITY + 5 {
            h.push(snap(i as f64));
        }
        let json = serde_json::to_string(&h).unwrap();
        let back: History<Vec3> = serde_json::from_str(&json).unwrap();
        assert_eq!(back.len(), h.len());
        for k in 0..h.len() {
            assert_eq!(back.back(k), h.back(k));
        }
    }

    #[test]
    fn oversized_sequence_is_rejected() {
        let v: Vec<Snapshot<Vec3>> = (0..=HISTORY_CAPACITY).map(|i| snap(i as f64)).collect();
        let json = serde_json::to_string(&v).unwrap();
        assert!(serde_json::from_str::<History<Vec3>>(&json).is_err());
    }
}
