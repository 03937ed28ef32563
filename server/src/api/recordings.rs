//! `/api/recordings`: the flight recorder's files — the list with each flight's summary, a
//! download, and a delete with the operator token.

use std::sync::Arc;

use axum::Json;
use axum::body::Body;
use axum::extract::{Path, State};
use axum::http::header;
use axum::response::{IntoResponse, Response};
use protocol::api::{ErrorBody, ErrorCode};
use protocol::recordings::RecordingEntry;

use super::AppState;
use super::auth::Operator;
use super::error::ApiError;
use super::openapi::WriteErrors;
use crate::hub::Hub;
use crate::recording::files;

/// The recording `name` in the recorder's folder, if the name is one and recording is on.
///
/// # Errors
/// 404 with the reason.
pub(crate) fn path_of(app: &AppState, name: &str) -> Result<std::path::PathBuf, ApiError> {
    let Some(recorder) = app.hub.recorder() else {
        return Err(ApiError::new(
            ErrorCode::NotFound,
            "recording is off on this station ([recording] enabled = false)",
        ));
    };
    if !files::valid_name(name) {
        return Err(ApiError::new(
            ErrorCode::NotFound,
            format!("{name:?} is not a recording's name (NAME.mcap, letters, digits, - _ .)"),
        ));
    }
    let path = recorder.settings.dir.join(name);
    if !path.is_file() {
        return Err(ApiError::new(
            ErrorCode::NotFound,
            format!("no recording {name}"),
        ));
    }
    Ok(path)
}

/// The recordings, newest first: name, size, state (recording, complete, cut) and, for a
/// complete one, its flight's summary (start, duration, RMS error, failsafes).
///
/// `GET /api/recordings`.
#[utoipa::path(get, path = "/api/recordings",
    responses(
        (status = 200, description = "The recordings (empty when recording is off)", body = Vec<RecordingEntry>),
        (status = 500, description = "The folder cannot be read", body = ErrorBody),
    ))]
pub(crate) async fn list(
    State(app): State<Arc<AppState>>,
) -> Result<Json<Vec<RecordingEntry>>, ApiError> {
    listing(&app.hub).await.map(Json)
}

/// The recordings, newest first (empty when recording is off); the folder is read off the
/// async workers.
///
/// # Errors
/// When the folder cannot be read.
pub(crate) async fn listing(hub: &Hub) -> Result<Vec<RecordingEntry>, ApiError> {
    let Some(recorder) = hub.recorder() else {
        return Ok(Vec::new());
    };
    let dir = recorder.settings.dir.clone();
    let live = recorder
        .status()
        .file
        .filter(|_| recorder.status().state == protocol::recordings::RecorderState::Recording);
    let listed = tokio::task::spawn_blocking(move || files::list(&dir, live.as_deref()))
        .await
        .map_err(|e| ApiError::new(ErrorCode::Internal, e.to_string()))?;
    listed.map_err(|e| ApiError::new(ErrorCode::Internal, format!("reading the folder: {e}")))
}

/// Whether `name` is the recording being written now.
pub(crate) fn is_live(hub: &Hub, name: &str) -> bool {
    hub.recorder().is_some_and(|r| {
        let st = r.status();
        st.state == protocol::recordings::RecorderState::Recording
            && st.file.as_deref() == Some(name)
    })
}

/// One recording's MCAP file (Foxglove, Lichtblick and the `mcap` readers open it).
///
/// `GET /api/recordings/{name}`.
#[utoipa::path(get, path = "/api/recordings/{name}",
    params(("name" = String, Path, description = "The recording's name, as listed")),
    responses(
        (status = 200, description = "The MCAP file", content_type = "application/octet-stream", body = Vec<u8>),
        (status = 404, description = "No such recording", body = ErrorBody),
    ))]
pub(crate) async fn download(
    State(app): State<Arc<AppState>>,
    Path(name): Path<String>,
) -> Result<Response, ApiError> {
    let path = path_of(&app, &name)?;
    let file = tokio::fs::File::open(&path)
        .await
        .map_err(|e| ApiError::new(ErrorCode::NotFound, format!("{name}: {e}")))?;
    let len = file.metadata().await.map(|m| m.len()).ok();
    let body = Body::from_stream(tokio_util::io::ReaderStream::new(file));
    let mut response = (
        [
            (header::CONTENT_TYPE, "application/octet-stream".to_owned()),
            (
                header::CONTENT_DISPOSITION,
                format!("attachment; filename=\"{name}\""),
            ),
        ],
        body,
    )
        .into_response();
    if let Some(len) = len {
        response
            .headers_mut()
            .insert(header::CONTENT_LENGTH, len.into());
    }
    Ok(response)
}

/// Deletes a recording and its summary (not the one being written).
///
/// `DELETE /api/recordings/{name}`.
#[utoipa::path(delete, path = "/api/recordings/{name}",
    security(("operator" = [])),
    params(("name" = String, Path, description = "The recording's name, as listed")),
    responses(
        (status = 200, description = "Deleted: the name, as a JSON string", body = String, content_type = "application/json"),
        (status = 404, description = "No such recording", body = ErrorBody),
        (status = 409, description = "It is being recorded", body = ErrorBody),
        (status = 500, description = "The file cannot be deleted", body = ErrorBody),
        WriteErrors,
    ))]
pub(crate) async fn delete(
    State(app): State<Arc<AppState>>,
    Operator(who): Operator,
    Path(name): Path<String>,
) -> Result<Json<String>, ApiError> {
    let path = path_of(&app, &name)?;
    if is_live(&app.hub, &name) {
        return Err(ApiError::new(
            ErrorCode::InvalidTransition,
            format!("{name} is being recorded; it can be deleted once the flight ends"),
        ));
    }
    tokio::fs::remove_file(&path)
        .await
        .map_err(|e| ApiError::new(ErrorCode::Internal, format!("deleting {name}: {e}")))?;
    let _ = tokio::fs::remove_file(files::summary_path(&path)).await;
    tracing::info!("recording {name} deleted by {who}");
    app.hub.emit_now(
        &who,
        protocol::EventKind::RecordingDeleted { file: name.clone() },
    );
    Ok(Json(name))
}
