//! `[server]`: the address, the operator token, the browser-facing limits and the station's
//! own state.

use std::path::{Path, PathBuf};
use std::time::Duration;

use serde::{Deserialize, Serialize};

use super::ConfigError;

/// `[server]`.
#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct ServerSection {
    /// Bind address `HOST:PORT`.
    pub addr: String,
    /// Operator token; generated at start when absent.
    pub token: Option<String>,
    /// Largest request body, bytes.
    pub body_limit_bytes: usize,
    /// WebSocket connections open at once (live, replay and Foxglove together).
    pub max_ws_clients: usize,
    /// Messages a WebSocket client may send in one second before it is closed.
    pub max_ws_messages_per_s: u32,
    /// Wrong `auth` messages on one WebSocket before it is closed.
    pub max_failed_auth: u32,
    /// Wrong tokens in a row from one address over REST before a back-off (429).
    pub rest_auth_backoff_after: u32,
    /// Seconds a client may take to send a request's head.
    pub header_read_timeout_s: f64,
    /// Seconds a request may take from its head to its answer (408 after).
    pub request_timeout_s: f64,
    /// Seconds a WebSocket may stay silent (no message, no pong) before it is closed.
    pub ws_idle_timeout_s: f64,
    /// DNS names the station answers to besides IP addresses and `localhost` (`Host`).
    pub allowed_hosts: Vec<String>,
    /// Origins (`scheme://host[:port]`) whose pages may open `/api/ws` besides the station's own.
    pub allowed_origins: Vec<String>,
    /// Origins whose pages may open `/foxglove` besides those (Foxglove's web app).
    pub foxglove_origins: Vec<String>,
    /// Serve the dashboard from this folder instead of the embedded build.
    pub dashboard_dir: Option<PathBuf>,
    /// The server's certificate chain (PEM) for HTTPS and WSS; with `tls_key`.
    pub tls_cert: Option<PathBuf>,
    /// The certificate's private key (PEM); with `tls_cert`.
    pub tls_key: Option<PathBuf>,
    /// Note each run in `state_dir`, to tell at the next start whether it ended cleanly.
    pub track_runs: bool,
    /// Where the run's marker goes (default `$XDG_STATE_HOME/beeline`, else
    /// `~/.local/state/beeline`).
    pub state_dir: Option<PathBuf>,
}

impl ServerSection {
    /// The names and origins served, lower case.
    pub(super) fn origins(&self) -> crate::api::origins::AllowedOrigins {
        crate::api::origins::AllowedOrigins {
            hosts: lower(&self.allowed_hosts),
            origins: lower(&self.allowed_origins),
            foxglove_origins: lower(&self.foxglove_origins),
        }
    }

    /// The TLS configuration `tls_cert` and `tls_key` give, if any.
    ///
    /// # Errors
    /// One of the two without the other, a file that cannot be read or holds no certificate or
    /// key, or a key that does not fit the certificate.
    pub(super) fn tls(
        &self,
    ) -> Result<Option<std::sync::Arc<tokio_rustls::rustls::ServerConfig>>, ConfigError> {
        use tokio_rustls::rustls;
        use tokio_rustls::rustls::pki_types::pem::PemObject;
        use tokio_rustls::rustls::pki_types::{CertificateDer, PrivateKeyDer};
        let invalid = |key, path: &Path, reason: String| ConfigError::Invalid {
            key,
            value: path.display().to_string(),
            reason,
        };
        let (cert, key) = match (&self.tls_cert, &self.tls_key) {
            (None, None) => return Ok(None),
            (Some(cert), Some(key)) => (cert, key),
            (Some(cert), None) => {
                return Err(invalid(
                    "server.tls_key",
                    cert,
                    "missing: tls_cert needs its key".to_owned(),
                ));
            }
            (None, Some(key)) => {
                return Err(invalid(
                    "server.tls_cert",
                    key,
                    "missing: tls_key needs its certificate".to_owned(),
                ));
            }
        };
        let chain: Vec<CertificateDer<'static>> = CertificateDer::pem_file_iter(cert)
            .and_then(Iterator::collect)
            .map_err(|e| {
                invalid(
                    "server.tls_cert",
                    cert,
                    format!("not a PEM certificate chain: {e}"),
                )
            })?;
        if chain.is_empty() {
            return Err(invalid(
                "server.tls_cert",
                cert,
                "holds no certificate".to_owned(),
            ));
        }
        let private = PrivateKeyDer::from_pem_file(key)
            .map_err(|e| invalid("server.tls_key", key, format!("not a PEM private key: {e}")))?;
        #[expect(
            deprecated,
            reason = "ring has no post-quantum key exchange; aws-lc-rs, which has, needs a C \
                      build with cmake that this workspace avoids"
        )]
        let provider = std::sync::Arc::new(rustls::crypto::ring::default_provider());
        let mut config = rustls::ServerConfig::builder_with_provider(provider)
            .with_safe_default_protocol_versions()
            .and_then(|b| b.with_no_client_auth().with_single_cert(chain, private))
            .map_err(|e| {
                invalid(
                    "server.tls_key",
                    key,
                    format!("does not serve the certificate: {e}"),
                )
            })?;
        config.alpn_protocols = vec![b"http/1.1".to_vec()];
        Ok(Some(std::sync::Arc::new(config)))
    }

    /// Where runs are noted, when they are.
    pub(super) fn run_state_dir(&self) -> Option<PathBuf> {
        self.track_runs.then(|| {
            self.state_dir
                .clone()
                .unwrap_or_else(crate::run_marker::default_state_dir)
        })
    }

    /// The connection limits, each checked against its range.
    ///
    /// # Errors
    /// [`ConfigError::Invalid`] naming the first limit out of its range.
    pub(super) fn limits(&self) -> Result<crate::api::limits::ConnectionLimits, ConfigError> {
        let within = |key, value: u64, range: std::ops::RangeInclusive<u64>| {
            if range.contains(&value) {
                Ok(())
            } else {
                Err(ConfigError::Invalid {
                    key,
                    value: value.to_string(),
                    reason: format!("must be in [{}, {}]", range.start(), range.end()),
                })
            }
        };
        let wide = |n: usize| u64::try_from(n).unwrap_or(u64::MAX);
        within(
            "server.body_limit_bytes",
            wide(self.body_limit_bytes),
            1024..=16 * 1024 * 1024,
        )?;
        within(
            "server.max_ws_clients",
            wide(self.max_ws_clients),
            1..=10_000,
        )?;
        within(
            "server.max_ws_messages_per_s",
            u64::from(self.max_ws_messages_per_s),
            1..=100_000,
        )?;
        within(
            "server.max_failed_auth",
            u64::from(self.max_failed_auth),
            1..=1000,
        )?;
        within(
            "server.rest_auth_backoff_after",
            u64::from(self.rest_auth_backoff_after),
            1..=1000,
        )?;
        let seconds = |key, s: f64| {
            if s.is_finite() && s > 0.0 && s <= 600.0 {
                Ok(Duration::from_secs_f64(s))
            } else {
                Err(ConfigError::Invalid {
                    key,
                    value: s.to_string(),
                    reason: "must be in (0, 600] s".to_owned(),
                })
            }
        };
        Ok(crate::api::limits::ConnectionLimits {
            body_limit_bytes: self.body_limit_bytes,
            max_ws_clients: self.max_ws_clients,
            max_ws_messages_per_s: self.max_ws_messages_per_s,
            max_failed_auth: self.max_failed_auth,
            rest_auth_backoff_after: self.rest_auth_backoff_after,
            header_read_timeout: seconds(
                "server.header_read_timeout_s",
                self.header_read_timeout_s,
            )?,
            request_timeout: seconds("server.request_timeout_s", self.request_timeout_s)?,
            ws_idle_timeout: seconds("server.ws_idle_timeout_s", self.ws_idle_timeout_s)?,
        })
    }
}

impl Default for ServerSection {
    fn default() -> Self {
        let limits = crate::api::limits::ConnectionLimits::default();
        Self {
            addr: "127.0.0.1:8080".to_owned(),
            token: None,
            body_limit_bytes: limits.body_limit_bytes,
            max_ws_clients: limits.max_ws_clients,
            max_ws_messages_per_s: limits.max_ws_messages_per_s,
            max_failed_auth: limits.max_failed_auth,
            rest_auth_backoff_after: limits.rest_auth_backoff_after,
            header_read_timeout_s: limits.header_read_timeout.as_secs_f64(),
            request_timeout_s: limits.request_timeout.as_secs_f64(),
            ws_idle_timeout_s: limits.ws_idle_timeout.as_secs_f64(),
            allowed_hosts: Vec::new(),
            allowed_origins: Vec::new(),
            foxglove_origins: vec!["https://app.foxglove.dev".to_owned()],
            dashboard_dir: None,
            tls_cert: None,
            tls_key: None,
            track_runs: true,
            state_dir: None,
        }
    }
}

fn lower(names: &[String]) -> Vec<String> {
    names
        .iter()
        .map(|n| n.trim().to_ascii_lowercase())
        .collect()
}
