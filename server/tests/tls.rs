//! Optional TLS (`[server] tls_cert`, `tls_key`): the station serves HTTPS and WSS with the
//! certificate it is given — a client that trusts the certificate's CA reads the status and
//! upgrades `/api/ws` over TLS — and answers nothing to plain HTTP; a half configuration or a
//! file that holds no certificate is refused naming its key. (The fixtures are a test CA and a
//! certificate it signed for 127.0.0.1, valid for a hundred years.)

use std::path::PathBuf;
use std::sync::Arc;

use tests::{start, test_config};
use tokio::io::{AsyncReadExt, AsyncWriteExt};
use tokio_rustls::rustls;

fn fixture(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("tests/fixtures/tls")
        .join(name)
}

/// A TLS client that trusts the fixtures' CA only.
fn client() -> tokio_rustls::TlsConnector {
    use rustls::pki_types::CertificateDer;
    use rustls::pki_types::pem::PemObject;
    let mut roots = rustls::RootCertStore::empty();
    for ca in CertificateDer::pem_file_iter(fixture("ca.pem")).expect("the CA") {
        roots
            .add(ca.expect("a certificate"))
            .expect("a trust anchor");
    }
    #[expect(deprecated, reason = "the station's provider (ring)")]
    let provider = Arc::new(rustls::crypto::ring::default_provider());
    let config = rustls::ClientConfig::builder_with_provider(provider)
        .with_safe_default_protocol_versions()
        .expect("TLS 1.2 and 1.3")
        .with_root_certificates(roots)
        .with_no_client_auth();
    tokio_rustls::TlsConnector::from(Arc::new(config))
}

/// Sends `request` over TLS to `addr`; the answer as far as it came (the first 4 KiB).
async fn over_tls(addr: std::net::SocketAddr, request: &str) -> String {
    let tcp = tokio::net::TcpStream::connect(addr)
        .await
        .expect("connects");
    let name = rustls::pki_types::ServerName::try_from("127.0.0.1").expect("a name");
    let mut tls = client()
        .connect(name, tcp)
        .await
        .expect("the TLS handshake");
    tls.write_all(request.as_bytes()).await.expect("writes");
    let mut buf = vec![0_u8; 4096];
    let mut got = 0;
    while got < 12 {
        let n = tls.read(&mut buf[got..]).await.expect("reads");
        if n == 0 {
            break;
        }
        got += n;
    }
    String::from_utf8_lossy(&buf[..got]).into_owned()
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_station_serves_https_and_wss_with_its_certificate_and_nothing_in_plain_http() {
    let mut config = test_config(4.0);
    config.server.tls_cert = Some(fixture("cert.pem"));
    config.server.tls_key = Some(fixture("key.pem"));
    let station = start(&config).await;
    let addr = station.addr;
    let status = over_tls(
        addr,
        &format!("GET /api/status HTTP/1.1\r\nhost: {addr}\r\nconnection: close\r\n\r\n"),
    )
    .await;
    assert!(status.starts_with("HTTP/1.1 200"), "{status}");
    let upgrade = over_tls(
        addr,
        &format!(
            "GET /api/ws HTTP/1.1\r\nhost: {addr}\r\nupgrade: websocket\r\nconnection: Upgrade\r\n\
             sec-websocket-version: 13\r\nsec-websocket-key: dGhlIHNhbXBsZSBub25jZQ==\r\n\r\n"
        ),
    )
    .await;
    assert!(upgrade.starts_with("HTTP/1.1 101"), "{upgrade}");
    // Plain HTTP to the TLS port: no HTTP answer.
    let mut tcp = tokio::net::TcpStream::connect(addr)
        .await
        .expect("connects");
    tcp.write_all(format!("GET /api/status HTTP/1.1\r\nhost: {addr}\r\n\r\n").as_bytes())
        .await
        .expect("writes");
    let mut answer = Vec::new();
    let _ = tokio::time::timeout(
        std::time::Duration::from_secs(15),
        tcp.read_to_end(&mut answer),
    )
    .await;
    assert!(
        !answer.starts_with(b"HTTP/1.1"),
        "{:?}",
        String::from_utf8_lossy(&answer)
    );
    station.stop().await;
}

#[test]
fn a_half_tls_configuration_or_a_file_without_a_certificate_is_refused_by_name() {
    let resolve = |cert: Option<PathBuf>, key: Option<PathBuf>| {
        let mut config = test_config(1.0);
        config.server.tls_cert = cert;
        config.server.tls_key = key;
        config
            .resolve(&server::config::Overrides::default())
            .map(|_| ())
            .map_err(|e| e.to_string())
    };
    let e = resolve(Some(fixture("cert.pem")), None).unwrap_err();
    assert!(e.contains("server.tls_key"), "{e}");
    let e = resolve(None, Some(fixture("key.pem"))).unwrap_err();
    assert!(e.contains("server.tls_cert"), "{e}");
    // The key given as the certificate: no certificate in it.
    let e = resolve(Some(fixture("key.pem")), Some(fixture("key.pem"))).unwrap_err();
    assert!(e.contains("server.tls_cert"), "{e}");
    // A certificate with another's key.
    let e = resolve(Some(fixture("ca.pem")), Some(fixture("key.pem"))).unwrap_err();
    assert!(e.contains("server.tls_key"), "{e}");
    assert!(resolve(Some(fixture("cert.pem")), Some(fixture("key.pem"))).is_ok());
}
