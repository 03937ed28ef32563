//! What the dashboard sends: client messages with correlation ids, and what each pending id was
//! for, so that a reply lands where the operator expects it (a rejected parameter next to its
//! field, a refused command in the status line).

use std::collections::BTreeMap;

use protocol::ws::TelemetryFormat;
use protocol::{ClientMessage, ClientRequest, Mode, ParamValue, StateCommand, Trajectory};

/// What a pending request was.
#[derive(Debug, Clone, PartialEq)]
pub enum Pending {
    /// The operator token.
    Auth,
    /// A flight command.
    Command(StateCommand),
    /// A parameter batch (its keys).
    Params(Vec<String>),
    /// A trajectory.
    Trajectory,
    /// A mode switch.
    Mode,
    /// A telemetry subscription.
    Subscribe,
    /// A status refresh.
    Status,
    /// The recordings' list.
    Recordings,
    /// A replay control (play, pause, speed, step, seek).
    Replay,
    /// Taking or giving up control.
    Control,
}

/// Numbers outgoing messages and remembers what they were for.
#[derive(Debug, Default)]
pub struct Outbox {
    next_id: u64,
    pending: BTreeMap<u64, Pending>,
}

impl Outbox {
    /// The JSON text of `request`, registered under a fresh id.
    pub fn message(&mut self, request: ClientRequest) -> String {
        self.next_id += 1;
        let kind = match &request {
            ClientRequest::Auth { .. } => Pending::Auth,
            ClientRequest::Command { command } => Pending::Command(*command),
            ClientRequest::SetParams { params } => {
                Pending::Params(params.keys().cloned().collect())
            }
            ClientRequest::SetTrajectory { .. } => Pending::Trajectory,
            ClientRequest::SetMode { .. } => Pending::Mode,
            ClientRequest::Subscribe { .. } => Pending::Subscribe,
            ClientRequest::GetStatus {} | ClientRequest::SetMocapBlocked { .. } => Pending::Status,
            ClientRequest::ListRecordings {} => Pending::Recordings,
            ClientRequest::TakeControl {} | ClientRequest::ReleaseControl {} => Pending::Control,
            ClientRequest::ReplayPlay {}
            | ClientRequest::ReplayPause {}
            | ClientRequest::ReplaySpeed { .. }
            | ClientRequest::ReplayStep { .. }
            | ClientRequest::ReplaySeek { .. } => Pending::Replay,
        };
        self.pending.insert(self.next_id, kind);
        ClientMessage {
            id: Some(self.next_id),
            request,
        }
        .to_text()
    }

    /// What the reply with `id` answers (and forgets it).
    pub fn resolve(&mut self, id: Option<u64>) -> Option<Pending> {
        id.and_then(|id| self.pending.remove(&id))
    }

    /// Requests still waiting for their reply.
    #[must_use]
    pub fn waiting(&self) -> usize {
        self.pending.len()
    }

    /// Forgets everything (the connection was lost).
    pub fn clear(&mut self) {
        self.pending.clear();
    }
}

/// Flight command.
#[must_use]
pub fn command(command: StateCommand) -> ClientRequest {
    ClientRequest::Command { command }
}

/// Operator token.
#[must_use]
pub fn auth(token: &str) -> ClientRequest {
    ClientRequest::Auth {
        token: token.trim().to_owned(),
    }
}

/// Telemetry at `rate_hz`, binary.
#[must_use]
pub fn subscribe(rate_hz: f64) -> ClientRequest {
    ClientRequest::Subscribe {
        rate_hz: Some(rate_hz),
        format: Some(TelemetryFormat::Binary),
    }
}

/// Mode switch.
#[must_use]
pub fn set_mode(mode: Mode) -> ClientRequest {
    ClientRequest::SetMode { mode }
}

/// Trajectory change.
#[must_use]
pub fn set_trajectory(trajectory: Trajectory) -> ClientRequest {
    ClientRequest::SetTrajectory { trajectory }
}

/// Parameter batch.
#[must_use]
pub fn set_params(params: BTreeMap<String, ParamValue>) -> ClientRequest {
    ClientRequest::SetParams { params }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn messages_carry_fresh_ids_and_replies_find_what_they_answer() {
        let mut out = Outbox::default();
        let a = out.message(command(StateCommand::Takeoff));
        let b = out.message(set_params(BTreeMap::from([(
            "position.kp_xy".to_owned(),
            ParamValue::Number(0.02),
        )])));
        let a: serde_json::Value = serde_json::from_str(&a).unwrap();
        let b: serde_json::Value = serde_json::from_str(&b).unwrap();
        assert_eq!(a["type"], "command");
        assert_eq!(a["command"], "takeoff");
        assert_eq!((a["id"].as_u64(), b["id"].as_u64()), (Some(1), Some(2)));
        assert_eq!(b["params"]["position.kp_xy"], 0.02);
        assert_eq!(
            out.resolve(Some(2)),
            Some(Pending::Params(vec!["position.kp_xy".to_owned()]))
        );
        assert_eq!(out.resolve(Some(2)), None, "a reply resolves once");
        assert_eq!(
            out.resolve(Some(1)),
            Some(Pending::Command(StateCommand::Takeoff))
        );
        assert_eq!(out.waiting(), 0);
    }

    #[test]
    fn the_server_parses_what_the_dashboard_sends() {
        let mut out = Outbox::default();
        for r in [
            auth(" secret-token "),
            subscribe(500.0),
            command(StateCommand::Kill),
        ] {
            let text = out.message(r.clone());
            let parsed = ClientMessage::parse(&text).unwrap();
            let expected = match r {
                ClientRequest::Auth { .. } => auth("secret-token"),
                other => other,
            };
            assert_eq!(parsed.request, expected);
        }
    }
}
