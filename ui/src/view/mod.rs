//! What the dashboard draws with egui, apart from the 3D viewer: the panels and the plots. They
//! read the [`DashState`](crate::state::DashState) and return what the operator asked for as
//! [`Actions`]; the browser app sends those. Built on the host too, so egui_kittest drives them
//! in tests.

pub mod banner;
pub mod checklist;
pub mod panels;
pub mod plots;
pub mod replay_bar;
pub mod status_bar;

#[cfg(all(test, not(target_arch = "wasm32")))]
mod tests;
#[cfg(all(test, not(target_arch = "wasm32")))]
mod truth_tests;

use protocol::{ClientRequest, StateCommand};

use crate::commands;

/// What the operator asked for during one frame, in order.
#[derive(Debug, Default, Clone, PartialEq)]
pub struct Actions {
    /// Requests for the station.
    pub requests: Vec<ClientRequest>,
    /// Present the operator token.
    pub authenticate: bool,
}

impl Actions {
    /// A flight command.
    pub fn command(&mut self, c: StateCommand) {
        self.requests.push(commands::command(c));
    }
}
