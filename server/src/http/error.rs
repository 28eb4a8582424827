//! The API's one error type: each variant maps to an HTTP status; 4xx bodies name the bad field,
//! 5xx are logged and answered without internals.

use axum::extract::Request;
use axum::http::{header, StatusCode};
use axum::middleware::Next;
use axum::response::{IntoResponse, Response};
use axum::Json;
use serde::Serialize;

use crate::expand::SpecError;
use crate::http::token_kind::TokenKind;

/// The body of every error reply: what went wrong and, for bad input, which field and what it
/// allows. (Flat fields rather than a flattened optional struct, whose OpenAPI schema,
/// `allOf[oneOf[null, ...]]`, no reply satisfies.)
#[derive(Debug, Serialize, utoipa::ToSchema)]
pub struct ErrorBody {
    pub error: String,
    /// The input refused: a JSON path of the body, a query parameter, or `authorization`
    /// (absent when no one input is at fault).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub field: Option<String>,
    /// What `field` allows; present with it, `null` when the error says it.
    #[serde(skip_serializing_if = "Option::is_none")]
    #[schema(value_type = Option<String>)]
    pub allowed: Option<Option<String>>,
}

impl ErrorBody {
    fn plain(error: String) -> Self {
        ErrorBody { error, field: None, allowed: None }
    }

    fn naming(error: String, field: &str, allowed: Option<String>) -> Self {
        ErrorBody { error, field: Some(field.into()), allowed: Some(allowed) }
    }
}

#[derive(Debug, thiserror::Error)]
pub enum ApiError {
    /// A sweep spec or request body that cannot be accepted; nothing was written.
    #[error("{0}")]
    Invalid(#[from] SpecError),
    /// No token, or not the one the route needs; nothing was read or written.
    #[error("this route needs {} (send `Authorization: Bearer <token>`; the server keeps it in {} in its data directory)", .0.describe(), .0.file_name())]
    Unauthorized(TokenKind),
    #[error("{what} {id} not found")]
    NotFound { what: &'static str, id: String },
    /// Something a found resource has only in some states (a point's final state), and why it
    /// is not there.
    #[error("{0}")]
    Absent(String),
    /// A request body over its route's limit (named with its flag); nothing was read past it.
    #[error("the request body is over the limit of {0}")]
    TooLarge(String),
    /// A worker report under a lease that is not the point's current one.
    #[error("{0}")]
    ForeignLease(String),
    /// A worker report under the point's lease after it expired.
    #[error("{0}")]
    ExpiredLease(String),
    #[error(transparent)]
    Internal(#[from] anyhow::Error),
}

impl From<sqlx::Error> for ApiError {
    fn from(e: sqlx::Error) -> Self {
        ApiError::Internal(e.into())
    }
}

impl ApiError {
    pub fn not_found(what: &'static str, id: impl ToString) -> Self {
        ApiError::NotFound { what, id: id.to_string() }
    }

    fn status(&self) -> StatusCode {
        match self {
            ApiError::Invalid(e) if e.malformed => StatusCode::BAD_REQUEST,
            ApiError::Invalid(_) => StatusCode::UNPROCESSABLE_ENTITY,
            ApiError::Unauthorized(_) => StatusCode::UNAUTHORIZED,
            ApiError::NotFound { .. } | ApiError::Absent(_) => StatusCode::NOT_FOUND,
            ApiError::TooLarge(_) => StatusCode::PAYLOAD_TOO_LARGE,
            ApiError::ForeignLease(_) => StatusCode::CONFLICT,
            ApiError::ExpiredLease(_) => StatusCode::GONE,
            ApiError::Internal(_) => StatusCode::INTERNAL_SERVER_ERROR,
        }
    }
}

impl IntoResponse for ApiError {
    fn into_response(self) -> Response {
        let status = self.status();
        let body = match &self {
            ApiError::Invalid(e) => ErrorBody::naming(e.to_string(), &e.field, e.allowed.clone()),
            ApiError::TooLarge(limit) => ErrorBody::naming(self.to_string(), "body", Some(format!("at most {limit}"))),
            ApiError::Internal(e) => {
                tracing::error!(error = format!("{e:#}"), "internal error");
                ErrorBody::plain("internal server error".into())
            }
            ApiError::Unauthorized(kind) => {
                let allowed = format!("Bearer <{}>", kind.describe().trim_start_matches("the "));
                let body = ErrorBody::naming(self.to_string(), "authorization", Some(allowed));
                return (status, [(header::WWW_AUTHENTICATE, "Bearer realm=\"yieldsweep\"")], Json(body))
                    .into_response();
            }
            other => ErrorBody::plain(other.to_string()),
        };
        (status, Json(body)).into_response()
    }
}

/// Longest refusal text read back from an extractor (axum's are a line).
const REFUSAL_TEXT_LIMIT: usize = 64 * 1024;

/// Gives every 4xx of the API the error body: a refusal by one of axum's extractors (a worker
/// report whose JSON lacks a field, a query that does not parse) comes as text/plain, which the
/// OpenAPI document does not promise and a client cannot read as `{error, field, allowed}`;
/// here it becomes the error body naming `body` or `query`.
pub async fn json_refusals(request: Request, next: Next) -> Response {
    let api = request.uri().path().starts_with("/api/");
    let response = next.run(request).await;
    let json = response
        .headers()
        .get(header::CONTENT_TYPE)
        .and_then(|c| c.to_str().ok())
        .is_some_and(|c| c.starts_with("application/json"));
    // A 413 is `body_limit`'s to word: it names the limit's flag.
    let too_large = response.status() == StatusCode::PAYLOAD_TOO_LARGE;
    if !api || !response.status().is_client_error() || json || too_large {
        return response;
    }
    let status = response.status();
    let text = match axum::body::to_bytes(response.into_body(), REFUSAL_TEXT_LIMIT).await {
        Ok(bytes) => String::from_utf8_lossy(&bytes).into_owned(),
        Err(_) => String::new(),
    };
    let field = if text.contains("query string") { "query" } else { "body" };
    let error = if text.is_empty() { status.canonical_reason().unwrap_or("refused").to_string() } else { text };
    let allowed = format!("the {field} the operation documents (GET /api/openapi.json)");
    (status, Json(ErrorBody::naming(error, field, Some(allowed)))).into_response()
}
