//! The peer's names for its ids. Every id on the wire is the *sending* side's own, announced by
//! a description (see [`crate::system`]); a receiver keeps one table per connection and matches
//! messages by name. A description for an id already known replaces it (stock peers echo
//! descriptions back).

use std::collections::HashMap;

/// The most ids of one kind a peer may describe (`vrpn_TranslationTable`'s 2000 entries).
pub const MAX_IDS: usize = 2000;

/// One connection's table of the peer's senders and types.
#[derive(Debug, Default, Clone)]
pub struct RemoteNames {
    senders: HashMap<i32, String>,
    types: HashMap<i32, String>,
}

/// Why a description was not taken.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum NamesError {
    /// A negative id (those are the system types').
    #[error("the peer described the negative id {0}")]
    NegativeId(i32),
    /// More than [`MAX_IDS`] ids of one kind.
    #[error("the peer described more than {MAX_IDS} ids")]
    TooMany,
}

fn insert(table: &mut HashMap<i32, String>, id: i32, name: &str) -> Result<(), NamesError> {
    if id < 0 {
        return Err(NamesError::NegativeId(id));
    }
    if table.len() >= MAX_IDS && !table.contains_key(&id) {
        return Err(NamesError::TooMany);
    }
    table.insert(id, name.to_owned());
    Ok(())
}

impl RemoteNames {
    /// Records a sender description.
    ///
    /// # Errors
    /// A negative id, or too many ids.
    pub fn describe_sender(&mut self, id: i32, name: &str) -> Result<(), NamesError> {
        insert(&mut self.senders, id, name)
    }

    /// Records a type description.
    ///
    /// # Errors
    /// A negative id, or too many ids.
    pub fn describe_type(&mut self, id: i32, name: &str) -> Result<(), NamesError> {
        insert(&mut self.types, id, name)
    }

    /// How many ids are named (senders and types together).
    #[must_use]
    pub fn len(&self) -> usize {
        self.senders.len() + self.types.len()
    }

    /// True when nothing is named yet.
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The name of the peer's sender `id`, if described.
    #[must_use]
    pub fn sender(&self, id: i32) -> Option<&str> {
        self.senders.get(&id).map(String::as_str)
    }

    /// The name of the peer's type `id`, if described.
    #[must_use]
    pub fn type_name(&self, id: i32) -> Option<&str> {
        self.types.get(&id).map(String::as_str)
    }
}
