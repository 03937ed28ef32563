//! One operator in control (issue 17 §3), over real sockets: the first client with the token to
//! change something takes control; another client's change is refused naming the holder until
//! it takes control over, which the holder sees; kill is accepted from anyone with the token;
//! a holder that disconnects gives control up; REST clients hold it per host.

use std::time::Duration;

use protocol::{EventKind, ServerMessage};
use serde_json::json;
use tests::{TOKEN, WsClient, request, start, test_config};

async fn operator(station: &server::serve::Station) -> (WsClient, String) {
    let mut c = WsClient::connect(station, "?rate_hz=10&history=false").await;
    let (ok, r) = c.call(json!({"type": "auth", "token": TOKEN})).await;
    assert!(ok, "{r}");
    let name = match &c.hello {
        Some(ServerMessage::Hello { client, .. }) => client.clone(),
        _ => unreachable!(),
    };
    (c, name)
}

fn mode(controller: &str) -> serde_json::Value {
    json!({"type": "set_mode", "mode": {"controller": controller, "estimator": "ekf"}})
}

/// The control changes `c` has seen, as `(from, to)`.
fn changes(c: &WsClient) -> Vec<(Option<String>, Option<String>)> {
    c.events
        .iter()
        .filter_map(|e| match &e.kind {
            EventKind::ControlChanged { from, to } => Some((from.clone(), to.clone())),
            _ => None,
        })
        .collect()
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_second_operator_is_refused_until_it_takes_control_and_the_holder_sees_the_take_over() {
    let station = start(&test_config(4.0)).await;
    let (mut a, a_name) = operator(&station).await;
    let (mut b, b_name) = operator(&station).await;
    let (ok, r) = a.call(mode("benchmark")).await;
    assert!(ok, "the first change takes control: {r}");
    let status = request(&station, "GET", "/api/status", None, None)
        .await
        .json;
    assert_eq!(status["control"]["who"], a_name.as_str());
    assert_eq!(status["operators"], 2);
    let (ok, r) = b.call(mode("mrac")).await;
    assert!(!ok, "{r}");
    assert_eq!(r["code"], "not_in_control");
    assert!(
        r["message"]
            .as_str()
            .is_some_and(|m| m.contains(&a_name) && m.contains("take control")),
        "{r}"
    );
    // Kill is never refused for want of control.
    let (ok, r) = b.command("kill").await;
    assert!(ok, "{r}");
    let (ok, r) = b.call(json!({"type": "take_control"})).await;
    assert!(ok, "{r}");
    assert_eq!(r["holder"]["who"], b_name.as_str());
    a.pump_for(Duration::from_millis(300)).await;
    assert!(
        changes(&a).contains(&(Some(a_name.clone()), Some(b_name.clone()))),
        "the holder saw the take-over: {:?}",
        changes(&a)
    );
    let (ok, r) = a.call(mode("benchmark")).await;
    assert!(!ok && r["code"] == "not_in_control", "{r}");
    let (ok, r) = b.call(mode("mrac")).await;
    assert!(ok, "{r}");
    // A holder that goes away gives control up; the next change takes it.
    drop(b);
    let mut freed = false;
    for _ in 0..50 {
        let s = request(&station, "GET", "/api/control", None, None)
            .await
            .json;
        if s["holder"].is_null() {
            freed = true;
            break;
        }
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
    assert!(freed, "control was not given up on disconnect");
    let (ok, r) = a.call(mode("benchmark")).await;
    assert!(ok, "{r}");
    station.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn rest_clients_hold_control_per_host_and_take_it_explicitly() {
    let station = start(&test_config(4.0)).await;
    let (mut a, a_name) = operator(&station).await;
    let (ok, r) = a.call(mode("benchmark")).await;
    assert!(ok, "{r}");
    let body = tests::json(&json!({"controller": "mrac", "estimator": "ekf"}));
    let refused = request(&station, "PUT", "/api/mode", Some(TOKEN), body.clone()).await;
    assert_eq!(refused.status, 409, "{}", refused.text);
    assert_eq!(refused.json["code"], "not_in_control");
    let unauthorised = request(&station, "POST", "/api/control", None, None).await;
    assert_eq!(unauthorised.status, 401, "taking control needs the token");
    let taken = request(&station, "POST", "/api/control", Some(TOKEN), None).await;
    assert_eq!(taken.status, 200, "{}", taken.text);
    assert!(
        taken.json["holder"]["who"]
            .as_str()
            .is_some_and(|w| w.starts_with("rest")),
        "{}",
        taken.text
    );
    let applied = request(&station, "PUT", "/api/mode", Some(TOKEN), body).await;
    assert_eq!(applied.status, 200, "{}", applied.text);
    a.pump_for(Duration::from_millis(300)).await;
    assert!(
        changes(&a)
            .iter()
            .any(|(from, to)| from.as_deref() == Some(a_name.as_str())
                && to.as_deref().is_some_and(|t| t.starts_with("rest"))),
        "{:?}",
        changes(&a)
    );
    let released = request(&station, "DELETE", "/api/control", Some(TOKEN), None).await;
    assert_eq!(released.status, 200, "{}", released.text);
    assert!(released.json["holder"].is_null(), "{}", released.text);
    station.stop().await;
}
