//! Locking a mutex that a panicked holder may have poisoned: the data is plain state the
//! station keeps going with, so the guard is taken either way.

use std::sync::{Mutex, MutexGuard, PoisonError};

/// The guard of `m`, poisoned or not.
pub fn lock<T>(m: &Mutex<T>) -> MutexGuard<'_, T> {
    m.lock().unwrap_or_else(PoisonError::into_inner)
}
