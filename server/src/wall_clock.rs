//! The wall clock, as the station stamps what it sends and receives.

/// Now, ns since the Unix epoch (0 before 1970, saturating far in the future).
#[must_use]
pub fn unix_ns() -> u64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| u64::try_from(d.as_nanos()).unwrap_or(u64::MAX))
}
