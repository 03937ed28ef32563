//! The operator token: given (from the configuration, the environment or a file) and checked,
//! or drawn from the operating system.

use super::ConfigError;

/// The token in the first line of `path`, trimmed.
pub(super) fn token_from_file(path: &str) -> Result<String, ConfigError> {
    let invalid = |reason: String| ConfigError::Invalid {
        key: "BEELINE_TOKEN_FILE",
        value: path.to_owned(),
        reason,
    };
    let text =
        std::fs::read_to_string(path).map_err(|e| invalid(format!("cannot be read ({e})")))?;
    let token = text.lines().next().unwrap_or_default().trim();
    if token.is_empty() {
        return Err(invalid("holds no token on its first line".to_owned()));
    }
    Ok(token.to_owned())
}

/// The operator token: the one given (at least 8 characters, no spaces), or a fresh one from
/// the OS (`true`: generated).
pub(super) fn operator_token(given: Option<&String>) -> Result<(String, bool), ConfigError> {
    let invalid = |value: &str, reason: String| ConfigError::Invalid {
        key: "server.token",
        value: value.to_owned(),
        reason,
    };
    match given {
        Some(t) if t.len() < 8 || t.chars().any(char::is_whitespace) => Err(invalid(
            "(hidden)",
            "must be at least 8 characters without spaces".to_owned(),
        )),
        Some(t) => Ok((t.clone(), false)),
        None => generate_token().map(|t| (t, true)).map_err(|e| {
            invalid(
                "(none)",
                format!("cannot draw one from the OS ({e}); set BEELINE_TOKEN"),
            )
        }),
    }
}

/// A 128-bit token from the operating system's random source, as 32 hex digits.
fn generate_token() -> Result<String, getrandom::Error> {
    let mut bytes = [0_u8; 16];
    getrandom::fill(&mut bytes)?;
    Ok(format!("{:032x}", u128::from_be_bytes(bytes)))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_generated_token_is_128_random_bits_in_hex_and_never_repeats() {
        let tokens: Vec<String> = (0..64)
            .map(|_| generate_token().expect("the OS has randomness"))
            .collect();
        for t in &tokens {
            assert!(
                t.len() == 32 && t.chars().all(|c| c.is_ascii_hexdigit()),
                "{t}"
            );
        }
        let distinct: std::collections::BTreeSet<&String> = tokens.iter().collect();
        assert_eq!(distinct.len(), tokens.len());
    }
}
