//! The parameters capability of the Foxglove endpoint: the station's parameter registry as the
//! protocol's parameters (`getParameters`, `setParameters`, `subscribeParameterUpdates`,
//! `unsubscribeParameterUpdates`; the server answers with `parameterValues`).
//!
//! A parameter's name is its registry key (`kp_xy`, `geofence_xy_m`, …) and its value the
//! registry's: a number (`type` `float64`), a boolean or a choice's name (a string). Getting is
//! open to every client; setting needs the operator token in the connection's URL
//! (`/foxglove?token=…`) and goes through [`Hub::patch_params`], the validation and
//! certification of `PATCH /api/params`: all of a message's parameters change, or none. A
//! refusal is a `status` error that says why, followed, when the request had an `id`, by the
//! values in force, so that a client's panel shows what the loop flies.

use std::collections::BTreeMap;

use controller::params::ParamValue;
use serde::Deserialize;
use serde_json::{Value, json};

use super::{Control, ERROR, WARNING, status};
use crate::hub::Hub;

/// The capabilities the endpoint declares in `serverInfo`.
pub(super) const CAPABILITIES: [&str; 2] = ["parameters", "parametersSubscribe"];

/// One entry of `setParameters`.
#[derive(Debug, Deserialize)]
struct Parameter {
    name: String,
    #[serde(default)]
    value: Option<Value>,
    #[serde(default, rename = "type")]
    kind: Option<String>,
}

#[derive(Debug, Deserialize)]
#[serde(rename_all = "camelCase")]
struct Names {
    parameter_names: Vec<String>,
    #[serde(default)]
    id: Option<String>,
}

#[derive(Debug, Deserialize)]
struct Set {
    parameters: Vec<Parameter>,
    #[serde(default)]
    id: Option<String>,
}

/// The `parameterValues` message of `values` (with the request's `id`, if any).
#[must_use]
pub(super) fn values_message(id: Option<&str>, values: &[(String, ParamValue)]) -> Value {
    let parameters: Vec<Value> = values
        .iter()
        .map(|(name, value)| match value {
            ParamValue::Number(x) => json!({"name": name, "value": x, "type": "float64"}),
            ParamValue::Bool(b) => json!({"name": name, "value": b}),
            ParamValue::Text(t) => json!({"name": name, "value": t}),
        })
        .collect();
    let mut m = json!({"op": "parameterValues", "parameters": parameters});
    if let Some(id) = id {
        m["id"] = json!(id);
    }
    m
}

/// The values of `names` in force (every parameter for an empty list), and the names that are
/// none.
fn values_of(hub: &Hub, names: &[String]) -> (Vec<(String, ParamValue)>, Vec<String>) {
    let all = hub.params();
    if names.is_empty() {
        return (all.into_iter().collect(), Vec::new());
    }
    let mut unknown = Vec::new();
    let mut values = Vec::new();
    for n in names {
        match all.get(n) {
            Some(v) => values.push((n.clone(), v.clone())),
            None => unknown.push(n.clone()),
        }
    }
    (values, unknown)
}

fn unknown_warning(op: &str, unknown: &[String]) -> Option<Control> {
    (!unknown.is_empty()).then(|| {
        status(
            WARNING,
            format!(
                "{op}: no parameter {} (GET /api/params/schema lists them)",
                unknown.join(", ")
            ),
        )
    })
}

/// `getParameters`: the values asked for (all for an empty list), unknown names warned of.
pub(super) fn get(hub: &Hub, op: &Value) -> Control {
    let q = match Names::deserialize(op) {
        Ok(q) => q,
        Err(e) => return status(ERROR, format!("bad getParameters: {e}")),
    };
    let (values, unknown) = values_of(hub, &q.parameter_names);
    let mut out: Vec<Control> = unknown_warning("getParameters", &unknown)
        .into_iter()
        .collect();
    out.push(Control::ParameterValues { id: q.id, values });
    super::batch(out)
}

/// `subscribeParameterUpdates` / `unsubscribeParameterUpdates`: the names (unknown ones warned
/// of on subscribing), or the refusal.
pub(super) fn subscription(hub: &Hub, op: &Value, subscribe: bool) -> Control {
    let name = if subscribe {
        "subscribeParameterUpdates"
    } else {
        "unsubscribeParameterUpdates"
    };
    let q = match Names::deserialize(op) {
        Ok(q) => q,
        Err(e) => return status(ERROR, format!("bad {name}: {e}; nothing was changed")),
    };
    if !subscribe {
        // Empty: all of them.
        return Control::UnsubscribeParams(q.parameter_names);
    }
    // Empty: every parameter.
    let (values, unknown) = values_of(hub, &q.parameter_names);
    let names = values.into_iter().map(|(n, _)| n).collect();
    let mut out = vec![Control::SubscribeParams(names)];
    out.extend(unknown_warning(name, &unknown));
    super::batch(out)
}

/// The registry value of one `setParameters` entry, or why it is none.
fn value_of(p: &Parameter) -> Result<ParamValue, String> {
    if let Some(kind) = p.kind.as_deref()
        && kind != "float64"
    {
        return Err(format!(
            "{}: type {kind:?} is not a parameter type of this station (numbers are float64, \
             the others booleans and strings)",
            p.name
        ));
    }
    match &p.value {
        None | Some(Value::Null) => Err(format!(
            "{}: a value is needed (parameters cannot be deleted)",
            p.name
        )),
        Some(Value::Number(n)) => n
            .as_f64()
            .map(ParamValue::Number)
            .ok_or_else(|| format!("{}: {n} is not a float64", p.name)),
        Some(Value::Bool(b)) if p.kind.is_none() => Ok(ParamValue::Bool(*b)),
        Some(Value::String(s)) if p.kind.is_none() => Ok(ParamValue::Text(s.clone())),
        Some(other) => Err(format!(
            "{}: {other} is not a number, a boolean or a string",
            p.name
        )),
    }
}

/// The values in force of the parameters `q` names, as the answer to its `id`.
fn in_force(hub: &Hub, q: &Set) -> Control {
    let names: Vec<String> = q.parameters.iter().map(|p| p.name.clone()).collect();
    Control::ParameterValues {
        id: q.id.clone(),
        values: values_of(hub, &names).0,
    }
}

/// The refusal of `q`: the error, and the values in force when it had an `id` (the client may
/// have shown its values already, and learns that they did not take).
fn refusal(hub: &Hub, q: &Set, message: String) -> Control {
    let mut out = vec![status(ERROR, message)];
    if q.id.is_some() {
        out.push(in_force(hub, q));
    }
    super::batch(out)
}

/// The refusal of a `setParameters` that came while the connection's previous one was still
/// being applied.
pub(super) fn refused_while_busy(hub: &Hub, op: &Value) -> Control {
    const BUSY: &str = "the previous setParameters is still being applied; nothing was changed";
    match Set::deserialize(op) {
        Ok(q) => refusal(hub, &q, BUSY.to_owned()),
        Err(_) => status(ERROR, BUSY.to_owned()),
    }
}

/// `setParameters` from `who`: through [`Hub::patch_params`] when the connection is the
/// operator's; the answer (the values in force when the request had an `id`), or the refusal.
pub(super) async fn set(hub: &Hub, op: &Value, operator: bool, who: &str) -> Control {
    let q = match Set::deserialize(op) {
        Ok(q) => q,
        Err(e) => {
            return status(
                ERROR,
                format!("bad setParameters: {e}; nothing was changed"),
            );
        }
    };
    let refuse = |hub: &Hub, message: String| refusal(hub, &q, message);
    if !operator {
        return refuse(
            hub,
            "setting parameters needs the operator token: connect to /foxglove?token=<token> \
             (the station's operator token); nothing was changed"
                .to_owned(),
        );
    }
    let mut changes = BTreeMap::new();
    let mut bad = Vec::new();
    for p in &q.parameters {
        match value_of(p) {
            Ok(v) => {
                changes.insert(p.name.clone(), v);
            }
            Err(e) => bad.push(e),
        }
    }
    if !bad.is_empty() {
        return refuse(
            hub,
            format!(
                "setParameters refused: {}; nothing was changed",
                bad.join("; ")
            ),
        );
    }
    if changes.is_empty() {
        return refuse(
            hub,
            "setParameters without parameters; nothing was changed".to_owned(),
        );
    }
    match hub.patch_params(changes, who).await {
        Ok(_) if q.id.is_some() => in_force(hub, &q),
        Ok(_) => Control::Batch(Vec::new()),
        Err(e) => {
            let details: Vec<String> = e.details.iter().map(ToString::to_string).collect();
            let message = if details.is_empty() {
                e.message
            } else {
                format!("{}: {}", e.message, details.join("; "))
            };
            refuse(hub, format!("setParameters: {message}"))
        }
    }
}

/// The `parameterValues` update of a `params_changed` event for a connection subscribed to
/// `subscribed`: the changed parameters it follows, with their new values.
#[must_use]
pub(super) fn update(
    subscribed: &std::collections::BTreeSet<String>,
    changes: &[controller::params::ParamChange],
) -> Option<Value> {
    let values: Vec<(String, ParamValue)> = changes
        .iter()
        .filter(|c| subscribed.contains(&c.key))
        .map(|c| (c.key.clone(), c.new.clone()))
        .collect();
    (!values.is_empty()).then(|| values_message(None, &values))
}
