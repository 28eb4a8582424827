//! Body limits that answer like every other refusal: a route's limit in bytes, named by its flag,
//! and a layer that turns axum's plain-text 413 for a body over it into the JSON error body
//! (`field`: `body`, `allowed`: the limit).

use std::sync::Arc;

use axum::extract::DefaultBodyLimit;
use axum::http::{header, StatusCode};
use axum::middleware::map_response;
use axum::response::{IntoResponse, Response};
use axum::Router;

use crate::http::error::ApiError;
use crate::AppState;

/// A body limit: its bytes, and how a refusal names it (`1024 KiB (--max-spec-kib)`).
#[derive(Debug, Clone)]
pub struct BodyLimit {
    pub bytes: usize,
    pub named: Arc<str>,
}

impl BodyLimit {
    pub fn kib(value: usize, flag: &str) -> BodyLimit {
        BodyLimit { bytes: value * 1024, named: format!("{value} KiB ({flag})").into() }
    }

    pub fn mib(value: usize, flag: &str) -> BodyLimit {
        BodyLimit { bytes: value * 1024 * 1024, named: format!("{value} MiB ({flag})").into() }
    }

    /// `router`'s routes take bodies of at most this; a larger one is refused with the JSON body.
    pub fn apply(self, router: Router<AppState>) -> Router<AppState> {
        router.layer(DefaultBodyLimit::max(self.bytes)).layer(map_response(move |response: Response| {
            let limit = self.clone();
            async move { limit.as_json(response) }
        }))
    }

    /// A 413 that is not JSON yet (axum's, from the body extractor) becomes ours. One that is
    /// already JSON came from a route's own, tighter limit inside this one, and stays.
    fn as_json(&self, response: Response) -> Response {
        let json = response.headers().get(header::CONTENT_TYPE).is_some_and(|t| t == "application/json");
        if response.status() != StatusCode::PAYLOAD_TOO_LARGE || json {
            return response;
        }
        ApiError::TooLarge(self.named.to_string()).into_response()
    }
}
