//! The query parameters each route takes, as its handler's `#[utoipa::path]` declares them
//! (`params(("name" = Option<T>, Query, ...))` or an `IntoParams` type): read once from the OpenAPI
//! document, so what a route accepts and what its documentation says are one list. The guard
//! refuses a request with any other parameter, 400 naming it, before its handler runs. The
//! dashboard's pages are left alone: their queries are the browser's.

use std::collections::HashMap;
use std::sync::OnceLock;

use axum::extract::{MatchedPath, Query, Request};
use axum::http::Method;
use axum::middleware::Next;
use axum::response::{IntoResponse, Response};
use utoipa::openapi::path::ParameterIn;

use crate::expand::SpecError;
use crate::http::dashboard;
use crate::http::error::ApiError;
use crate::openapi;

/// `(method, OpenAPI path)` to the query parameters the operation declares.
type Declared = HashMap<(Method, String), Vec<String>>;

fn declared() -> &'static Declared {
    static DECLARED: OnceLock<Declared> = OnceLock::new();
    DECLARED.get_or_init(|| {
        let mut doc = openapi::document();
        let mut out = Declared::new();
        for (path, item) in doc.paths.paths.iter_mut() {
            for (method, op) in openapi::operations_mut(item) {
                let names = op.parameters.iter().flatten().filter(|p| p.parameter_in == ParameterIn::Query);
                out.insert((method, path.clone()), names.map(|p| p.name.clone()).collect());
            }
        }
        out
    })
}

/// The query parameters the route at `path` (as axum writes it: `{id}`, `{*rest}`) takes for
/// `method`; `None` for a route the document does not have (its coverage test fails then).
pub fn allowed(method: &Method, path: &str) -> Option<&'static [String]> {
    let method = if method == Method::HEAD { Method::GET } else { method.clone() };
    declared().get(&(method, path.replace("{*", "{"))).map(Vec::as_slice)
}

/// Refuses a request whose query has a parameter its route does not declare (400: `field` the
/// parameter, `allowed` the route's, or `none`). A query that does not parse is left to the
/// handler's own extractor.
pub async fn guard(request: Request, next: Next) -> Response {
    let route = request.extensions().get::<MatchedPath>().map(|m| m.as_str().to_owned());
    // The dashboard's pages read their own query in the browser (`/compare?sweeps=`).
    let route = route.filter(|r| !dashboard::PAGES.contains(&r.as_str()));
    if let (Some(route), Some(_)) = (route, request.uri().query()) {
        let given = Query::<Vec<(String, String)>>::try_from_uri(request.uri()).map(|q| q.0).unwrap_or_default();
        if let Some(allowed) = allowed(request.method(), &route) {
            if let Some((unknown, _)) = given.iter().find(|(k, _)| !allowed.contains(k)) {
                let list = if allowed.is_empty() { "none".to_string() } else { allowed.join(", ") };
                let reason = format!("not a query parameter of {} {route}", request.method());
                return ApiError::from(SpecError::malformed(unknown, reason, &list)).into_response();
            }
        }
    }
    next.run(request).await
}
