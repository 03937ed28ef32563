//! A fixed-capacity ring buffer: the newest `capacity` items, oldest first. Telemetry and events
//! go through it, so memory stays bounded however long the page is open.

use std::collections::VecDeque;

/// The newest `capacity` items.
#[derive(Debug, Clone)]
pub struct Ring<T> {
    items: VecDeque<T>,
    capacity: usize,
    dropped: u64,
}

impl<T> Ring<T> {
    /// An empty ring holding at most `capacity` (≥ 1) items.
    #[must_use]
    pub fn new(capacity: usize) -> Self {
        let capacity = capacity.max(1);
        Self {
            items: VecDeque::with_capacity(capacity),
            capacity,
            dropped: 0,
        }
    }

    /// Appends `item`, dropping the oldest when full.
    pub fn push(&mut self, item: T) {
        if self.items.len() == self.capacity {
            self.items.pop_front();
            self.dropped += 1;
        }
        self.items.push_back(item);
    }

    /// Items, oldest first.
    #[must_use]
    pub fn iter(&self) -> impl DoubleEndedIterator<Item = &T> + ExactSizeIterator {
        self.items.iter()
    }

    /// The newest item.
    #[must_use]
    pub fn last(&self) -> Option<&T> {
        self.items.back()
    }

    /// The newest item, to change in place.
    pub fn last_mut(&mut self) -> Option<&mut T> {
        self.items.back_mut()
    }

    /// Number of items held.
    #[must_use]
    pub fn len(&self) -> usize {
        self.items.len()
    }

    /// True when empty.
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.items.is_empty()
    }

    /// Items pushed out because the ring was full.
    #[must_use]
    pub fn dropped(&self) -> u64 {
        self.dropped
    }

    /// The items from the first one for which `keep` holds (items must be ordered so that
    /// `keep` is false, then true), found by binary search.
    pub fn since(&self, keep: impl Fn(&T) -> bool) -> impl Iterator<Item = &T> {
        let start = self.items.partition_point(|x| !keep(x));
        self.items.range(start..)
    }

    /// Empties the ring.
    pub fn clear(&mut self) {
        self.items.clear();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn keeps_the_newest_items_oldest_first_and_counts_the_dropped() {
        let mut r = Ring::new(3);
        for i in 0..5 {
            r.push(i);
        }
        assert_eq!(r.iter().copied().collect::<Vec<_>>(), [2, 3, 4]);
        assert_eq!((r.len(), r.dropped(), r.last()), (3, 2, Some(&4)));
    }

    #[test]
    fn since_finds_the_window_start_by_binary_search() {
        let mut r = Ring::new(100);
        for i in 0..100 {
            r.push(f64::from(i) * 0.5);
        }
        let w: Vec<f64> = r.since(|t| *t >= 40.0).copied().collect();
        assert_eq!(w.first(), Some(&40.0));
        assert_eq!(w.len(), 20);
        assert_eq!(r.since(|t| *t > 1000.0).count(), 0);
    }
}
