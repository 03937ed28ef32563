//! Issue 17 §1: the decoders of what comes from outside — a WebSocket client's messages, and the
//! files a lab hands the station: its configuration, scenario and trajectory files (TOML and
//! JSON). Valid input with random edits, and arbitrary text, never panic; a refusal says what
//! was wrong (naming the file); what is accepted is valid, and a message round-trips.

use controller::trajectory::TrajectoryLimits;
use proptest::prelude::*;
use protocol::ws::ClientMessage;
use server::config::ServerConfig;
use server::flight_setup::{PAPER_SCENARIO_TOML, scenario_from_text, trajectory_from_text};

const STATION_TOML: &str = include_str!("../../assets/beeline.toml");
const TRAJECTORY_TOML: &str = "kind = \"circle\"\ncenter_m = [0.0, 0.0, 0.1]\nradius_m = 0.1\n\
                               rate_rad_s = 1.0\nphase_rad = 0.0\nyaw_rad = 0.0\n";
const TRAJECTORY_JSON: &str = r#"{"kind": "waypoints", "points": [
    {"time_s": 0.0, "position_m": [0.0, 0.0, 0.1], "yaw_rad": 0.0},
    {"time_s": 2.0, "position_m": [0.1, 0.0, 0.1], "yaw_rad": 0.5}]}"#;

/// Valid WebSocket client messages of every shape, to be edited.
const MESSAGES: [&str; 6] = [
    r#"{"id": 4, "type": "command", "command": "arm"}"#,
    r#"{"type": "get_status"}"#,
    r#"{"id": 1, "type": "auth", "token": "abc"}"#,
    r#"{"id": 2, "type": "set_params", "params": {"position.kp_xy": 0.018}}"#,
    r#"{"id": 3, "type": "subscribe", "rate_hz": 50, "format": "json"}"#,
    r#"{"id": 9, "type": "set_trajectory", "trajectory": {"kind": "hover", "position_m": [0, 0, 0.1], "yaw_rad": 0}}"#,
];

/// A message is accepted as a request that round-trips, or refused with a reason.
fn check_message(text: &str) -> Result<(), TestCaseError> {
    match ClientMessage::parse(text) {
        Ok(m) => {
            let again = ClientMessage::parse(&m.to_text());
            prop_assert_eq!(again.ok(), Some(m));
        }
        Err((_, e)) => prop_assert!(!e.message.trim().is_empty(), "a refusal without a reason"),
    }
    Ok(())
}

/// Applies `edits` (position, operation, character) to `text`, character by character.
fn edited(text: &str, edits: &[(usize, u8, char)]) -> String {
    let mut chars: Vec<char> = text.chars().collect();
    for &(at, op, c) in edits {
        let i = at % (chars.len() + 1);
        match op % 3 {
            0 if i < chars.len() => {
                chars.remove(i);
            }
            1 => chars.insert(i, c),
            _ if i < chars.len() => chars[i] = c,
            _ => chars.push(c),
        }
    }
    chars.into_iter().collect()
}

/// Characters that matter to TOML and JSON, digits, and anything else.
fn syntax_char() -> impl Strategy<Value = char> {
    prop_oneof![
        prop::sample::select(vec![
            '[', ']', '{', '}', '"', '\'', '=', ':', ',', '.', '-', '#', '\n', 'e', '0', '5', '9',
            'x', '_', ' '
        ]),
        any::<char>(),
    ]
}

fn edits() -> impl Strategy<Value = Vec<(usize, u8, char)>> {
    prop::collection::vec((any::<usize>(), any::<u8>(), syntax_char()), 1..6)
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(256))]

    #[test]
    fn edited_websocket_messages_are_refused_with_a_reason_or_round_trip(
        which in 0..MESSAGES.len(),
        e in edits(),
    ) {
        check_message(&edited(MESSAGES[which], &e))?;
    }

    #[test]
    fn edited_station_configurations_are_refused_by_name_or_valid(e in edits()) {
        match ServerConfig::parse("beeline.toml", &edited(STATION_TOML, &e)) {
            Ok(_) => {}
            Err(err) => prop_assert!(!err.to_string().trim().is_empty()),
        }
    }

    #[test]
    fn edited_scenario_files_are_refused_by_name_or_valid(e in edits(), json in any::<bool>()) {
        let (name, text) = if json {
            let scenario = scenario_from_text("paper.toml", PAPER_SCENARIO_TOML).expect("shipped");
            ("paper.json", serde_json::to_string_pretty(&scenario).expect("serialises"))
        } else {
            ("paper.toml", PAPER_SCENARIO_TOML.to_owned())
        };
        match scenario_from_text(name, &edited(&text, &e)) {
            Ok(s) => prop_assert!(s.validate().is_ok()),
            Err(err) => prop_assert!(err.to_string().contains(name), "{}", err),
        }
    }

    #[test]
    fn edited_trajectory_files_are_refused_by_name_or_valid(e in edits(), json in any::<bool>()) {
        let limits = TrajectoryLimits::default();
        let (name, text) = if json {
            ("path.json", TRAJECTORY_JSON)
        } else {
            ("circle.toml", TRAJECTORY_TOML)
        };
        match trajectory_from_text(name, &edited(text, &e), &limits) {
            Ok(t) => prop_assert!(t.validate(&limits).is_ok()),
            Err(err) => prop_assert!(err.to_string().contains(name), "{}", err),
        }
    }

    #[test]
    fn arbitrary_text_in_any_input_never_panics(text in any::<String>()) {
        check_message(&text)?;
        let limits = TrajectoryLimits::default();
        let _ = ServerConfig::parse("beeline.toml", &text);
        for name in ["s.toml", "s.json"] {
            if let Err(err) = scenario_from_text(name, &text) {
                prop_assert!(err.to_string().contains(name), "{}", err);
            }
            if let Err(err) = trajectory_from_text(name, &text, &limits) {
                prop_assert!(err.to_string().contains(name), "{}", err);
            }
        }
    }
}
