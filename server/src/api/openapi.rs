//! The OpenAPI 3.1 document of the REST API (`GET /api/openapi.json`), written out by hand from
//! the wire types in `protocol`: every route in [`super::ROUTES`] and nothing else (a test
//! checks both directions).

use axum::Json;
use serde_json::{Value, json};

fn schema(name: &str) -> Value {
    json!({"$ref": format!("#/components/schemas/{name}")})
}

fn body(name: &str) -> Value {
    json!({"required": true, "content": {"application/json": {"schema": schema(name)}}})
}

fn ok(description: &str, name: &str) -> Value {
    json!({"description": description, "content": {"application/json": {"schema": schema(name)}}})
}

fn error(description: &str) -> Value {
    ok(description, "ErrorBody")
}

fn write_errors(mut responses: Value, extra: &[(&str, &str)]) -> Value {
    let r = responses
        .as_object_mut()
        .map(std::mem::take)
        .unwrap_or_default();
    let mut r = r;
    for (code, d) in [
        ("400", "Malformed JSON, unknown fields or wrong types"),
        ("401", "No or a wrong operator token; nothing applied"),
        ("413", "Body larger than the server accepts"),
        ("415", "Body is not application/json"),
        ("503", "The flight loop did not answer in time"),
    ]
    .iter()
    .chain(extra)
    {
        r.insert((*code).to_owned(), error(d));
    }
    Value::Object(r)
}

fn vec3() -> Value {
    json!({"type": "array", "items": {"type": "number"}, "minItems": 3, "maxItems": 3})
}

fn trajectory_schema() -> Value {
    let kind = |k: &str, props: Value, required: &[&str]| {
        let mut p = props;
        if let Some(o) = p.as_object_mut() {
            o.insert("kind".to_owned(), json!({"const": k}));
        }
        let mut req: Vec<&str> = vec!["kind"];
        req.extend_from_slice(required);
        json!({"type": "object", "properties": p, "required": req, "additionalProperties": false})
    };
    let num = json!({"type": "number"});
    json!({"description": "A reference trajectory in 𝒩 (n3 up), SI units. Validated against the geofence and the vehicle's speed and acceleration limits.",
        "oneOf": [
        kind("hover", json!({"position_m": vec3(), "yaw_rad": num}), &["position_m", "yaw_rad"]),
        kind("circle", json!({"center_m": vec3(), "radius_m": num, "rate_rad_s": num, "phase_rad": num, "yaw_rad": num}),
            &["center_m", "radius_m", "rate_rad_s", "phase_rad", "yaw_rad"]),
        kind("figure_eight", json!({"center_m": vec3(), "amplitude_x_m": num, "amplitude_y_m": num, "rate_rad_s": num, "yaw_rad": num}),
            &["center_m", "amplitude_x_m", "amplitude_y_m", "rate_rad_s", "yaw_rad"]),
        kind("waypoints", json!({"points": {"type": "array", "minItems": 1, "items": {
            "type": "object", "additionalProperties": false, "required": ["time_s", "position_m", "yaw_rad"],
            "properties": {"time_s": num, "position_m": vec3(), "yaw_rad": num}}}}), &["points"]),
        kind("transfer", json!({"from": schema("Setpoint"), "to": schema("Setpoint"), "duration_s": num}), &["from", "to", "duration_s"]),
        kind("takeoff", json!({"from_m": vec3(), "to_m": vec3(), "duration_s": num, "yaw_rad": num}), &["from_m", "to_m", "duration_s"]),
        kind("landing", json!({"from_m": vec3(), "to_ground_m": num, "duration_s": num, "yaw_rad": num}), &["from_m", "to_ground_m", "duration_s"]),
    ]})
}

/// A measured 3-vector: `null` stands where a value is not finite (JSON has no NaN; during a
/// `non_finite` failsafe).
fn measured_vec3() -> Value {
    json!({"type": "array", "minItems": 3, "maxItems": 3, "items": {"type": ["number", "null"]},
        "description": "null where the value is not finite (during a non_finite failsafe)"})
}

fn components() -> Value {
    let num = json!({"type": "number"});
    let states = json!({"type": "string", "enum": ["disarmed", "armed", "taking_off", "flying", "landing", "landed", "failsafe", "killed"]});
    let reasons = json!({"type": ["string", "null"], "enum": ["mocap_stale", "geofence", "tilt", "non_finite", null]});
    let param_value = json!({"description": "A number (real and integer parameters), a boolean, or a choice name.",
        "oneOf": [{"type": "number"}, {"type": "boolean"}, {"type": "string"}]});
    json!({
        "ErrorBody": {"type": "object", "required": ["code", "message", "details"], "properties": {
            "code": {"type": "string", "enum": ["bad_request", "unauthorized", "not_found", "method_not_allowed", "invalid_transition", "not_ready", "payload_too_large", "unsupported_media_type", "invalid", "unavailable", "internal"]},
            "message": {"type": "string"},
            "details": {"type": "array", "items": {"type": "object", "required": ["key", "value", "reason"], "properties": {
                "key": {"type": "string"}, "value": {"type": "string"}, "reason": {"type": "string"},
                "min": {"type": ["number", "null"]}, "max": {"type": ["number", "null"]}}}},
            "state": states}},
        "FlightState": states,
        "Mode": {"type": "object", "additionalProperties": false, "required": ["controller", "estimator"], "properties": {
            "controller": {"type": "string", "enum": ["mrac", "benchmark"]},
            "estimator": {"type": "string", "enum": ["ekf", "lpf"]}}},
        "LoopTiming": {"type": "object", "properties": {
            "ticks": {"type": "integer"}, "step_median_us": num, "step_max_us": num,
            "lateness_p50_us": num, "lateness_p99_us": num, "lateness_max_us": num,
            "overruns": {"type": "integer"}, "overruns_total": {"type": "integer"},
            "telemetry_drops_total": {"type": "integer"}, "paced": {"type": "boolean"}, "speed": num}},
        "Status": {"type": "object", "properties": {
            "state": states, "failsafe": reasons, "mode": schema("Mode"),
            "tick": {"type": "integer"}, "time_s": num, "flight_time_s": num,
            "position_m": measured_vec3(), "reference_m": measured_vec3(), "attitude_rpy_rad": measured_vec3(),
            "trajectory": {"type": "string"}, "mocap_blocked": {"type": "boolean"},
            "timing": schema("LoopTiming"), "clients": {"type": "integer"},
            "vehicle": {"type": "string"}, "scenario": {"type": "string"},
            "sample_age_s": {"type": ["number", "null"], "description": "Age of the newest telemetry sample the station holds (wall clock now minus its stamp at the source), s; null before the first."},
            "flight_loop": {"type": "string", "enum": ["running", "stalled", "stopped", "panicked"],
                "description": "running; stalled: no tick for more than 50 ms; stopped or panicked: the loop thread ended, and every flight command is refused."},
            "geofence": {"type": "object", "additionalProperties": false, "required": ["min_m", "max_m"],
                "description": "The failsafe's box in force, 𝒩, m: leaving it fires the geofence failsafe.",
                "properties": {"min_m": vec3(), "max_m": vec3()}}}},
        "ParamValue": param_value,
        "ParamSchemaEntry": {"type": "object", "required": ["key", "unit", "type", "default", "min", "max", "step", "in_flight", "doc"], "properties": {
            "key": {"type": "string"}, "unit": {"type": "string"},
            "type": {"type": "string", "enum": ["real", "integer", "bool", "choice"]},
            "choices": {"type": "array", "items": {"type": "string"}},
            "default": schema("ParamValue"), "min": num, "max": num, "step": num,
            "in_flight": {"type": "boolean"}, "doc": {"type": "string"}}},
        "ParamMap": {"type": "object", "additionalProperties": schema("ParamValue")},
        "ParamsApplied": {"type": "object", "properties": {
            "applied": schema("ParamMap"),
            "changes": {"type": "array", "items": {"type": "object", "properties": {
                "key": {"type": "string"}, "old": schema("ParamValue"), "new": schema("ParamValue")}}}}},
        "Setpoint": {"type": "object", "additionalProperties": false, "properties": {
            "position_m": vec3(), "velocity_m_s": vec3(), "acceleration_m_s2": vec3(), "yaw_rad": num, "yaw_rate_rad_s": num}},
        "Trajectory": trajectory_schema(),
        "FlightCommandReply": {"type": "object", "properties": {"state": states}},
        "MocapBlock": {"type": "object", "additionalProperties": false, "required": ["blocked"], "properties": {"blocked": {"type": "boolean"}}},
    })
}

/// The document.
#[must_use]
pub fn document() -> Value {
    let bearer = json!([{"operator": []}]);
    json!({
        "openapi": "3.1.0",
        "info": {
            "title": "Beeline ground station",
            "version": env!("CARGO_PKG_VERSION"),
            "description": "REST API of the Beeline ground station. Reads are open; every write needs the operator token as `Authorization: Bearer <token>`. Every error has the ErrorBody shape. Telemetry, events and the same commands are also available over the WebSocket at /api/ws (see the protocol crate's documentation)."
        },
        "components": {
            "schemas": components(),
            "securitySchemes": {"operator": {"type": "http", "scheme": "bearer"}}
        },
        "paths": {
            "/api/status": {"get": {"summary": "Flight state, mode, tick, flight time, pose and reference, loop timing, clients",
                "responses": {"200": ok("Status", "Status")}}},
            "/api/params/schema": {"get": {"summary": "Every parameter with key, unit, default, min, max, step, in-flight flag and doc",
                "responses": {"200": {"description": "Schema", "content": {"application/json": {"schema": {"type": "array", "items": schema("ParamSchemaEntry")}}}}}}},
            "/api/params": {
                "get": {"summary": "Current parameter values", "responses": {"200": ok("Values by key", "ParamMap")}},
                "patch": {"summary": "Change parameters atomically (all or nothing); position gains are certified (A Hurwitz, Lyapunov P ≻ 0)",
                    "security": bearer, "requestBody": body("ParamMap"),
                    "responses": write_errors(json!({"200": ok("The values now in force", "ParamsApplied")}),
                        &[("422", "Unknown key, wrong type, out of bounds, ground-only in flight, or uncertifiable gains; details name each")])}},
            "/api/trajectory": {
                "get": {"summary": "The mission trajectory", "responses": {"200": ok("Trajectory", "Trajectory")}},
                "put": {"summary": "Replace the mission trajectory; mid-flight it blends in smoothly",
                    "security": bearer, "requestBody": body("Trajectory"),
                    "responses": write_errors(json!({"200": ok("The trajectory now in force", "Trajectory")}),
                        &[("422", "Outside the geofence or the vehicle's limits, or not finite")])}},
            "/api/mode": {
                "get": {"summary": "Controller and estimator in use", "responses": {"200": ok("Mode", "Mode")}},
                "put": {"summary": "Switch controller and estimator mid-flight, bumplessly",
                    "security": bearer, "requestBody": body("Mode"),
                    "responses": write_errors(json!({"200": ok("The mode now in force", "Mode")}), &[])}},
            "/api/flight/{command}": {"post": {"summary": "Flight command: arm, disarm, takeoff, land, kill (never waits behind other commands), reset",
                "security": bearer,
                "parameters": [{"name": "command", "in": "path", "required": true, "schema": {"type": "string", "enum": ["arm", "disarm", "takeoff", "land", "kill", "reset"]}}],
                "responses": write_errors(json!({"200": ok("The state after the command", "FlightCommandReply")}),
                    &[("404", "No such command"), ("409", "Invalid in the current state (the body names it), or the vehicle is not ready")])}},
            "/api/sim/mocap": {
                "get": {"summary": "Whether the simulated mocap is blocked", "responses": {"200": ok("Block flag", "MocapBlock")}},
                "put": {"summary": "Block or restore the simulated mocap (a dropout drill: the stale-mocap failsafe fires after failsafe.mocap_stale_s)",
                    "security": bearer, "requestBody": body("MocapBlock"),
                    "responses": write_errors(json!({"200": ok("The flag now in force", "MocapBlock")}), &[])}},
            "/api/openapi.json": {"get": {"summary": "This document", "responses": {"200": {"description": "OpenAPI 3.1"}}}},
            "/api/ws": {"get": {"summary": "WebSocket upgrade: hello, telemetry (binary or JSON, `?rate_hz=…&format=binary|json`), events, commands with ids",
                "parameters": [
                    {"name": "rate_hz", "in": "query", "required": false, "schema": {"type": "number", "minimum": 0, "maximum": 2000, "default": 50}},
                    {"name": "format", "in": "query", "required": false, "schema": {"type": "string", "enum": ["binary", "json"], "default": "binary"}}],
                "responses": {"101": {"description": "Switching protocols"}, "400": error("Not a WebSocket upgrade, or a bad query"), "422": error("rate_hz out of range")}}},
        }
    })
}

/// `GET /api/openapi.json`.
pub async fn serve() -> Json<Value> {
    Json(document())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_document_lists_exactly_the_routes() {
        let doc = document();
        let paths = doc["paths"].as_object().unwrap();
        let mut documented: Vec<(String, String)> = paths
            .iter()
            .flat_map(|(p, ops)| {
                ops.as_object()
                    .unwrap()
                    .keys()
                    .map(move |m| (m.clone(), p.clone()))
            })
            .collect();
        documented.sort();
        let mut routes: Vec<(String, String)> = super::super::ROUTES
            .iter()
            .map(|(m, p)| ((*m).to_owned(), (*p).to_owned()))
            .collect();
        routes.sort();
        assert_eq!(documented, routes);
    }

    #[test]
    fn every_reference_resolves() {
        let doc = document();
        let text = doc.to_string();
        let schemas = doc["components"]["schemas"].as_object().unwrap();
        for piece in text.split("#/components/schemas/").skip(1) {
            let name: String = piece.chars().take_while(|c| c.is_alphanumeric()).collect();
            assert!(schemas.contains_key(&name), "dangling $ref {name}");
        }
    }
}
