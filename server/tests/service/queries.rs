//! Every route refuses a query parameter it does not take, with a 400 naming it and the ones it
//! takes (`query::guard`, from the OpenAPI document), changing nothing; the parameters it does
//! take still reach it. The dashboard's pages are served whatever their query.

use axum::http::StatusCode;
use yieldsweep_server::http::{dashboard, query};
use yieldsweep_server::{routes, Config};

use crate::harness::spawn_app;

#[tokio::test]
async fn every_route_refuses_an_unknown_query_parameter_naming_it_and_what_it_takes() {
    let app = spawn_app().await;
    let config = Config::for_tests(app.dir.path().to_path_buf());
    let before = app.fingerprint().await;
    let routes = routes(&config);
    for (method, path) in routes.listed() {
        // Any segment matches a route's `{id}`, `{name}` or `{*path}`.
        let uri: String =
            path.split('/').map(|s| if s.starts_with('{') { "1" } else { s }).collect::<Vec<_>>().join("/");
        let reply = app.send_raw(method.as_str(), &format!("{uri}?bogus_param=1"), Some("{}")).await;
        // A page of the dashboard reads its query in the browser.
        if dashboard::PAGES.contains(path) {
            assert_eq!(reply.0, StatusCode::OK, "{method} {path}");
            continue;
        }
        let body: serde_json::Value = serde_json::from_slice(&reply.1).unwrap_or_default();
        assert_eq!(reply.0, StatusCode::BAD_REQUEST, "{method} {path}: {body}");
        assert_eq!(body["field"], "bogus_param", "{method} {path}: {body}");
        let allowed = query::allowed(method, path).expect("documented");
        let want = if allowed.is_empty() { "none".to_string() } else { allowed.join(", ") };
        assert_eq!(body["allowed"], want.as_str(), "{method} {path}");
    }
    assert_eq!(app.fingerprint().await, before, "a refused query changed something");
    assert_eq!(query::allowed(&axum::http::Method::POST, "/api/sweeps").unwrap(), ["dry_run"]);
    assert_eq!(query::allowed(&axum::http::Method::GET, "/api/events").unwrap(), ["token"]);
    // Declared parameters pass, and a query that is empty is no parameter.
    assert_eq!(app.get("/api/sweeps?").await.0, StatusCode::OK);
    let token = app.state.tokens.api.secret().expose();
    assert_eq!(app.status(&format!("/api/events?token={token}"), None).await, StatusCode::OK);
}
