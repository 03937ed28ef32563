//! Issue 17 §1: the WebSocket client-message decoder on input from outside. Arbitrary text and
//! valid messages with random edits never panic; a refusal is a 400-class error with a sentence
//! that says what was wrong; whatever is accepted is a request that round-trips.

use proptest::prelude::*;
use protocol::ws::ClientMessage;

/// Valid messages of every shape, to be edited.
const VALID: [&str; 6] = [
    r#"{"id": 4, "type": "command", "command": "arm"}"#,
    r#"{"type": "get_status"}"#,
    r#"{"id": 1, "type": "auth", "token": "abc"}"#,
    r#"{"id": 2, "type": "set_params", "params": {"position.kp_xy": 0.018}}"#,
    r#"{"id": 3, "type": "subscribe", "rate_hz": 50, "format": "json"}"#,
    r#"{"id": 9, "type": "set_trajectory", "trajectory": {"kind": "hover", "position_m": [0, 0, 0.1], "yaw_rad": 0}}"#,
];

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

/// Characters that matter to JSON, and some that do not.
fn json_char() -> impl Strategy<Value = char> {
    prop_oneof![
        prop::sample::select(vec![
            '{', '}', '[', ']', '"', ':', ',', '\\', '-', '.', 'e', '0', '9', ' ', 'n', 't'
        ]),
        any::<char>(),
    ]
}

fn check(text: &str) -> Result<(), TestCaseError> {
    match ClientMessage::parse(text) {
        Ok(m) => {
            let again = ClientMessage::parse(&m.to_text());
            prop_assert_eq!(again.ok(), Some(m));
        }
        Err((_, e)) => {
            prop_assert!(!e.message.trim().is_empty(), "a refusal without a reason");
        }
    }
    Ok(())
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(512))]

    #[test]
    fn arbitrary_text_never_panics_and_a_refusal_says_why(text in any::<String>()) {
        check(&text)?;
    }

    #[test]
    fn edited_valid_messages_never_panic_and_a_refusal_says_why(
        which in 0..VALID.len(),
        edits in prop::collection::vec((any::<usize>(), any::<u8>(), json_char()), 1..6),
    ) {
        check(&edited(VALID[which], &edits))?;
    }
}
