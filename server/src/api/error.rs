//! The API's one error shape on the wire, and the JSON body extractor that answers every
//! malformed body with it (instead of axum's plain-text rejections).

use axum::Json;
use axum::body::Bytes;
use axum::extract::rejection::JsonRejection;
use axum::extract::{FromRequest, Request};
use axum::http::header::CONTENT_TYPE;
use axum::http::{HeaderMap, HeaderValue, StatusCode};
use axum::response::{IntoResponse, Response};
use protocol::api::{ErrorBody, ErrorCode};

/// An [`ErrorBody`] answered with its HTTP status.
#[derive(Debug, Clone)]
pub struct ApiError(pub ErrorBody);

impl ApiError {
    /// An error without details.
    #[must_use]
    pub fn new(code: ErrorCode, message: impl Into<String>) -> Self {
        Self(ErrorBody::new(code, message))
    }
}

impl From<ErrorBody> for ApiError {
    fn from(e: ErrorBody) -> Self {
        Self(e)
    }
}

impl IntoResponse for ApiError {
    fn into_response(self) -> Response {
        let status =
            StatusCode::from_u16(self.0.http_status()).unwrap_or(StatusCode::INTERNAL_SERVER_ERROR);
        let retry_after = self.0.retry_after_s;
        let mut response = (status, Json(capped(self.0))).into_response();
        let headers = response.headers_mut();
        if let Some(seconds) = retry_after {
            headers.insert(axum::http::header::RETRY_AFTER, seconds.into());
        }
        if status == StatusCode::UNAUTHORIZED {
            // RFC 9110 §11.6.1: a 401 carries the challenge — the operator token, as a bearer.
            headers.insert(
                axum::http::header::WWW_AUTHENTICATE,
                HeaderValue::from_static("Bearer realm=\"beeline\""),
            );
        }
        response
    }
}

/// `body` with at most [`MAX_ERROR_DETAILS`](super::limits::MAX_ERROR_DETAILS) details, its
/// message saying how many there were: a request with thousands of bad keys gets a short answer.
#[must_use]
pub fn capped(mut body: ErrorBody) -> ErrorBody {
    let n = body.details.len();
    let max = super::limits::MAX_ERROR_DETAILS;
    if n > max {
        body.details.truncate(max);
        body.message = format!("{} (the first {max} of {n} problems)", body.message);
    }
    body
}

/// A JSON request body; any problem with it is an [`ApiError`] naming what was wrong.
#[derive(Debug, Clone)]
pub struct JsonBody<T>(pub T);

impl<S, T> FromRequest<S> for JsonBody<T>
where
    T: serde::de::DeserializeOwned,
    S: Send + Sync,
{
    type Rejection = ApiError;

    async fn from_request(req: Request, state: &S) -> Result<Self, Self::Rejection> {
        if !is_json_content_type(req.headers()) {
            return Err(ApiError::new(
                ErrorCode::UnsupportedMediaType,
                "the request body must be JSON with `Content-Type: application/json`",
            ));
        }
        let bytes = Bytes::from_request(req, state).await.map_err(|r| {
            if r.status() == StatusCode::PAYLOAD_TOO_LARGE {
                ApiError::new(
                    ErrorCode::PayloadTooLarge,
                    "the request body is larger than the server accepts",
                )
            } else {
                ApiError::new(
                    ErrorCode::BadRequest,
                    format!("unreadable body: {}", r.body_text()),
                )
            }
        })?;
        // serde keeps the last of a repeated key silently: refuse repeats before it looks.
        protocol::json::check_unique_keys(&bytes).map_err(|e| {
            ApiError::new(
                ErrorCode::BadRequest,
                format!("malformed request body: {e}"),
            )
        })?;
        match Json::<T>::from_bytes(&bytes) {
            Ok(Json(v)) => Ok(Self(v)),
            Err(rejection) => Err(from_json_rejection(&rejection)),
        }
    }
}

/// `application/json`, or any `application/…+json`, with or without parameters.
fn is_json_content_type(headers: &HeaderMap) -> bool {
    let Some(value) = headers.get(CONTENT_TYPE).and_then(|v| v.to_str().ok()) else {
        return false;
    };
    let essence = value
        .split(';')
        .next()
        .unwrap_or_default()
        .trim()
        .to_ascii_lowercase();
    essence == "application/json"
        || essence
            .strip_prefix("application/")
            .is_some_and(|sub| sub.ends_with("+json"))
}

fn from_json_rejection(r: &JsonRejection) -> ApiError {
    let code = match r.status() {
        StatusCode::PAYLOAD_TOO_LARGE => ErrorCode::PayloadTooLarge,
        StatusCode::UNSUPPORTED_MEDIA_TYPE => ErrorCode::UnsupportedMediaType,
        _ => ErrorCode::BadRequest,
    };
    let message = match code {
        ErrorCode::PayloadTooLarge => {
            "the request body is larger than the server accepts".to_owned()
        }
        ErrorCode::UnsupportedMediaType => {
            "the request body must be JSON with `Content-Type: application/json`".to_owned()
        }
        _ => format!("malformed request body: {}", r.body_text()),
    };
    ApiError::new(code, message)
}
