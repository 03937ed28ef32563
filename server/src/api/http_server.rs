//! The station's HTTP/1.1 server: the router served by hyper with the time-outs a station on a
//! lab network needs, which `axum::serve` leaves unset. A client must send a request's head
//! within `[server] header_read_timeout_s` (one that trickles its headers, a slowloris, is
//! dropped), and a request must be answered — its body read — within `request_timeout_s`
//! (408 otherwise; a WebSocket's upgrade is answered at once and is not limited after it). With
//! `[server] tls_cert` and `tls_key` every connection is TLS (rustls): HTTPS and WSS, the
//! handshake within the header time-out. Each connection is served on its own task; on
//! shutdown every connection is asked to finish its request and close.

use std::net::SocketAddr;
use std::time::Duration;

use axum::Router;
use axum::body::Body;
use axum::extract::ConnectInfo;
use axum::http::Request;
use hyper::body::Incoming;
use hyper_util::rt::{TokioIo, TokioTimer};
use hyper_util::service::TowerToHyperService;
use tokio::net::TcpListener;
use tokio::sync::{oneshot, watch};
use tower::ServiceExt as _;

/// How long a client may take, for what.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct HttpTimeouts {
    /// From a connection's opening to the end of its TLS handshake, and
    /// from the first byte of a request (or a connection's opening) to its head's end.
    pub header_read: Duration,
    /// From a request's head to its answer (the body read and handled).
    pub request: Duration,
}

impl Default for HttpTimeouts {
    fn default() -> Self {
        Self {
            header_read: Duration::from_secs(10),
            request: Duration::from_secs(30),
        }
    }
}

/// The time-out layer's bare 408 as the API's error shape, closing the connection (RFC 9110
/// §15.5.9: the server "SHOULD send the close connection option").
async fn timed_out_as_error_body(response: axum::response::Response) -> axum::response::Response {
    use axum::http::{HeaderValue, StatusCode, header};
    use axum::response::IntoResponse as _;
    if response.status() != StatusCode::REQUEST_TIMEOUT
        || response.headers().contains_key(header::CONTENT_TYPE)
    {
        return response;
    }
    let mut answer = super::error::ApiError::new(
        protocol::api::ErrorCode::RequestTimeout,
        "the request did not arrive within server.request_timeout_s; the connection closes",
    )
    .into_response();
    answer
        .headers_mut()
        .insert(header::CONNECTION, HeaderValue::from_static("close"));
    answer
}

/// Serves `router` on `listener` (over TLS with `tls`) until `shutdown` fires, then asks every
/// connection to close.
pub async fn serve(
    listener: TcpListener,
    router: Router,
    (timeouts, tls): (HttpTimeouts, Option<tokio_rustls::TlsAcceptor>),
    mut shutdown: oneshot::Receiver<()>,
) {
    let router = router
        .layer(tower_http::timeout::TimeoutLayer::with_status_code(
            axum::http::StatusCode::REQUEST_TIMEOUT,
            timeouts.request,
        ))
        .layer(axum::middleware::map_response(timed_out_as_error_body));
    let (closing, closed) = watch::channel(false);
    loop {
        let (tcp, peer) = tokio::select! {
            accepted = listener.accept() => match accepted {
                Ok(a) => a,
                Err(e) => {
                    // Out of descriptors, say: the connections that hold them go first.
                    tracing::warn!("accepting a connection: {e}");
                    tokio::time::sleep(Duration::from_millis(50)).await;
                    continue;
                }
            },
            _ = &mut shutdown => break,
        };
        // Telemetry frames are small and latency-bound: no Nagle coalescing.
        let _ = tcp.set_nodelay(true);
        let (router, closed, tls) = (router.clone(), closed.clone(), tls.clone());
        tokio::spawn(async move {
            let Some(acceptor) = tls else {
                return connection(tcp, peer, router, timeouts, closed).await;
            };
            match tokio::time::timeout(timeouts.header_read, acceptor.accept(tcp)).await {
                Ok(Ok(stream)) => connection(stream, peer, router, timeouts, closed).await,
                Ok(Err(e)) => tracing::debug!("TLS handshake with {peer}: {e}"),
                Err(_) => tracing::debug!("TLS handshake with {peer}: timed out"),
            }
        });
    }
    let _ = closing.send(true);
}

/// Serves one connection from `peer` (its address is every request's `ConnectInfo`).
async fn connection<I>(
    io: I,
    peer: SocketAddr,
    router: Router,
    timeouts: HttpTimeouts,
    mut closing: watch::Receiver<bool>,
) where
    I: tokio::io::AsyncRead + tokio::io::AsyncWrite + Unpin + Send + 'static,
{
    let service = router.map_request(move |request: Request<Incoming>| {
        let mut request = request.map(Body::new);
        request.extensions_mut().insert(ConnectInfo(peer));
        request
    });
    let mut builder = hyper::server::conn::http1::Builder::new();
    builder
        .timer(TokioTimer::new())
        .header_read_timeout(timeouts.header_read);
    let conn = builder
        .serve_connection(TokioIo::new(io), TowerToHyperService::new(service))
        .with_upgrades();
    let mut conn = std::pin::pin!(conn);
    let mut asked_to_close = false;
    loop {
        tokio::select! {
            result = conn.as_mut() => {
                if let Err(e) = result {
                    tracing::debug!("connection from {peer}: {e}");
                }
                return;
            }
            _ = closing.wait_for(|c| *c), if !asked_to_close => {
                asked_to_close = true;
                conn.as_mut().graceful_shutdown();
            }
        }
    }
}
