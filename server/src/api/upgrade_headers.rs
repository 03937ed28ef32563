//! The WebSocket handshake's headers as OpenAPI header parameters of `GET /api/ws` and
//! `GET /foxglove`, so that the document says what the upgrade needs (RFC 6455 §4.1) and a
//! client that follows it gets `101 Switching Protocols`, not a `400` the document did not
//! announce. The patterns say exactly what the server accepts: the tokens are matched without
//! regard to case, and `Connection` may list other tokens beside `upgrade`.

use utoipa::IntoParams;
use utoipa::openapi::Required;
use utoipa::openapi::path::{Parameter, ParameterBuilder, ParameterIn};
use utoipa::openapi::schema::{ObjectBuilder, Type};

/// A token matched without regard to case, as an ECMA-262 pattern (JSON Schema has no flags).
fn any_case(token: &str) -> String {
    token
        .chars()
        .map(|c| {
            if c.is_ascii_alphabetic() {
                format!("[{}{}]", c.to_ascii_uppercase(), c.to_ascii_lowercase())
            } else {
                regex_escape(c)
            }
        })
        .collect()
}

fn regex_escape(c: char) -> String {
    if "\\^$.|?*+()[]{}/".contains(c) {
        format!("\\{c}")
    } else {
        c.to_string()
    }
}

/// A token matched exactly, as an ECMA-262 pattern.
fn exact(token: &str) -> String {
    token.chars().map(regex_escape).collect()
}

/// A comma-separated list that holds one of the `alternatives` (patterns) among others.
fn list_holding(alternatives: &[String]) -> String {
    format!("^(.*,[ \\t]*)?({})([ \\t]*,.*)?$", alternatives.join("|"))
}

fn header(
    name: &str,
    description: &str,
    pattern: Option<String>,
    values: Option<&[&str]>,
) -> Parameter {
    let mut schema = ObjectBuilder::new()
        .schema_type(Type::String)
        .pattern(pattern);
    if let Some(values) = values {
        schema = schema.enum_values(Some(values.iter().copied()));
    }
    ParameterBuilder::new()
        .name(name)
        .parameter_in(ParameterIn::Header)
        .required(Required::True)
        .description(Some(description))
        .schema(Some(schema.build()))
        .build()
}

/// The headers every WebSocket upgrade needs.
fn handshake() -> Vec<Parameter> {
    vec![
        header(
            "Upgrade",
            "`websocket` (any case)",
            Some(format!("^{}$", any_case("websocket"))),
            None,
        ),
        header(
            "Connection",
            "A list holding `upgrade` (any case)",
            Some(list_holding(&[any_case("upgrade")])),
            None,
        ),
        header(
            "Sec-WebSocket-Version",
            "13 (RFC 6455)",
            None,
            Some(&["13"]),
        ),
        header(
            "Sec-WebSocket-Key",
            "The client's nonce (RFC 6455: 16 random bytes in base64)",
            None,
            None,
        ),
    ]
}

/// The handshake of `GET /api/ws`.
pub(crate) struct WebSocketHeaders;

impl IntoParams for WebSocketHeaders {
    fn into_params(_: impl Fn() -> Option<ParameterIn>) -> Vec<Parameter> {
        handshake()
    }
}

/// The handshake of `GET /foxglove`, which also needs one of the Foxglove subprotocols offered.
pub(crate) struct FoxgloveHeaders;

impl IntoParams for FoxgloveHeaders {
    fn into_params(_: impl Fn() -> Option<ParameterIn>) -> Vec<Parameter> {
        let mut params = handshake();
        params.push(header(
            "Sec-WebSocket-Protocol",
            "The subprotocols offered, holding `foxglove.websocket.v1` or `foxglove.sdk.v1`",
            Some(list_holding(&super::foxglove::SUBPROTOCOLS.map(exact))),
            None,
        ));
        params
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_patterns_spell_every_case_and_escape_the_dots() {
        assert_eq!(any_case("ws"), "[Ww][Ss]");
        assert_eq!(any_case("a.v1"), "[Aa]\\.[Vv]1");
        assert_eq!(
            list_holding(&[any_case("upgrade")]),
            "^(.*,[ \\t]*)?([Uu][Pp][Gg][Rr][Aa][Dd][Ee])([ \\t]*,.*)?$"
        );
        assert_eq!(exact("foxglove.sdk.v1"), "foxglove\\.sdk\\.v1");
    }
}
