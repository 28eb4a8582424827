//! The OpenAPI 3.1 document of the whole public API, served at `GET /api/openapi.json`: every
//! route with its method, path and query parameters, its request and response bodies (the worker
//! protocol's types, the error body) and the token it needs. The operations come from the
//! handlers' `#[utoipa::path]` attributes, listed in [`ApiDoc`]; the dashboard's pages from
//! [`dashboard::PAGES`]; the tokens from [`auth::need`], the policy the server applies. The
//! coverage test checks the document against the routes the app serves ([`crate::routes`]).

use std::sync::OnceLock;

use axum::http::{header, Method};
use axum::response::IntoResponse;
use utoipa::openapi::content::ContentBuilder;
use utoipa::openapi::path::{HttpMethod, Operation, OperationBuilder, ParameterBuilder, ParameterIn};
use utoipa::openapi::response::ResponseBuilder;
use utoipa::openapi::schema::{ObjectBuilder, Type};
use utoipa::openapi::security::{HttpAuthScheme, HttpBuilder, SecurityRequirement, SecurityScheme};
use utoipa::openapi::{Components, Ref, Required};
use utoipa::OpenApi;

use crate::api::{bundle, compare, export, extend, figures, goal, lifecycle, points, removal, schema, sweeps};
use crate::http::auth::{need, Need};
use crate::http::error::ErrorBody;
use crate::http::routes::Routes;
use crate::http::token_kind::TokenKind;
use crate::http::{dashboard, events, metrics};
use crate::worker_api::{lease, snapshots, states};

/// Every documented handler. A route's handler is listed here once it has its attribute.
#[derive(OpenApi)]
#[openapi(
    info(
        title = "yieldsweep",
        description = "The sweep service: submit sweeps, follow and export their points, and the worker protocol \
                       (`/api/worker/*`). Each operation's `security` says which bearer token it needs: \
                       `worker_token` for the worker protocol, `api_token` for anything that changes state; a \
                       read listing both `{}` and `api_token` is open unless the server runs with `--lock-reads`."
    ),
    paths(
        crate::healthz,
        dashboard::asset, dashboard::examples, dashboard::example,
        sweeps::create, sweeps::list, sweeps::show, sweeps::cancel, sweeps::points,
        lifecycle::edit, removal::remove,
        export::csv_results, export::json_results,
        bundle::series_csv, bundle::bundle_zip,
        compare::compare_json, compare::compare_csv, compare::figure_json, compare::figure_svg,
        figures::fits_json, figures::fits_csv, figures::figure_json, figures::figure_svg, figures::figure_png,
        goal::goal,
        points::show, points::series_csv, points::map,
        extend::extend,
        lease::lease, lease::heartbeat, lease::result, lease::failure, lease::release,
        snapshots::upload, snapshots::download,
        states::upload_final_state, states::upload_end_state, states::upload_final_snapshot,
        states::download_start_state, states::download_extended, points::download,
        schema::schema_json, events::stream, metrics::scrape, openapi_json,
    ),
    components(schemas(ErrorBody, crate::science::forecast::CostRange)),
    tags(
        (name = "sweeps", description = "Sweeps: submit, follow, cancel, export, fit and plot"),
        (name = "points", description = "Points: status, results, series, maps, final states, extensions"),
        (name = "worker", description = "The worker protocol (the `yieldsweep-protocol` crate's messages)"),
        (name = "dashboard", description = "The browser dashboard"),
        (name = "service", description = "Health, events, metrics and this document"),
    )
)]
struct ApiDoc;

pub fn routes() -> Routes {
    Routes::new().get("/api/openapi.json", openapi_json)
}

/// This document.
#[utoipa::path(get, path = "/api/openapi.json", tag = "service",
    responses((status = 200, description = "The OpenAPI 3.1 document of the whole public API", body = Object)))]
async fn openapi_json() -> impl IntoResponse {
    static JSON: OnceLock<String> = OnceLock::new();
    let json = JSON.get_or_init(|| serde_json::to_string_pretty(&document_json()).expect("the document serialises"));
    ([(header::CONTENT_TYPE, "application/json")], json.as_str())
}

/// What a comparison's `sweeps` takes: 2 to 12 ids, comma-separated (spaces around them allowed).
const COMPARED_IDS: &str = "^ *[0-9]+ *(, *[0-9]+ *){1,11}$";

/// The document as served: [`document`], with the constraints utoipa's attributes cannot state
/// from the core's tables: the sweep spec's JSON Schema (`SweepSpec`, [`schema::sweep_json_schema`])
/// as the body of `POST /api/sweeps`, and the form of a comparison's `sweeps`.
pub fn document_json() -> serde_json::Value {
    let mut doc = serde_json::to_value(document()).expect("the document serialises");
    doc["components"]["schemas"]["SweepSpec"] = schema::sweep_json_schema();
    doc["paths"]["/api/sweeps"]["post"]["requestBody"]["content"]["application/json"]["schema"] =
        serde_json::json!({ "$ref": "#/components/schemas/SweepSpec" });
    for (path, item) in doc["paths"].as_object_mut().expect("paths").iter_mut() {
        if !path.starts_with("/api/compare") {
            continue;
        }
        for op in item.as_object_mut().expect("a path item").values_mut() {
            for p in op["parameters"].as_array_mut().into_iter().flatten().filter(|p| p["name"] == "sweeps") {
                p["schema"]["pattern"] = serde_json::json!(COMPARED_IDS);
            }
        }
    }
    doc
}

/// The document: [`ApiDoc`], the dashboard's pages, the error replies and each operation's token.
pub fn document() -> utoipa::openapi::OpenApi {
    let mut doc = ApiDoc::openapi();
    for page in dashboard::PAGES {
        doc.paths.add_path_operation(page, vec![HttpMethod::Get], page_operation(page));
    }
    let components = doc.components.get_or_insert_with(Components::new);
    for (kind, name) in [(TokenKind::Api, "api_token"), (TokenKind::Worker, "worker_token")] {
        let about =
            format!("{}: `<data-dir>/{}`, sent as `Authorization: Bearer <token>`", kind.describe(), kind.file_name());
        let scheme = HttpBuilder::new().scheme(HttpAuthScheme::Bearer).description(Some(about)).build();
        components.add_security_scheme(name, SecurityScheme::Http(scheme));
    }
    for (path, item) in doc.paths.paths.iter_mut() {
        for (method, operation) in operations_mut(item) {
            document_access(operation, &method, path);
        }
    }
    doc
}

/// A dashboard page: `index.html`, whose script draws the page of its path.
fn page_operation(page: &str) -> Operation {
    let html = ContentBuilder::new().schema(Some(ObjectBuilder::new().schema_type(Type::String))).build();
    let mut op = OperationBuilder::new()
        .tag("dashboard")
        .summary(Some(format!("The dashboard's page {page}")))
        .response("200", ResponseBuilder::new().description("`index.html`").content("text/html", html));
    if page.contains("{id}") {
        let id = ParameterBuilder::new()
            .name("id")
            .parameter_in(ParameterIn::Path)
            .required(Required::True)
            .schema(Some(ObjectBuilder::new().schema_type(Type::Integer)));
        op = op.parameter(id);
    }
    op.build()
}

/// The operations of a path, with their methods.
pub fn operations_mut(item: &mut utoipa::openapi::PathItem) -> Vec<(Method, &mut Operation)> {
    [
        (Method::GET, &mut item.get),
        (Method::PUT, &mut item.put),
        (Method::POST, &mut item.post),
        (Method::DELETE, &mut item.delete),
        (Method::OPTIONS, &mut item.options),
        (Method::HEAD, &mut item.head),
        (Method::PATCH, &mut item.patch),
        (Method::TRACE, &mut item.trace),
    ]
    .into_iter()
    .filter_map(|(method, op)| op.as_mut().map(|op| (method, op)))
    .collect()
}

/// Says which token the operation needs ([`need`], with reads open and locked), and that a
/// refusal has the error body: 401 without the token, 409 and 410 for a report under a lease
/// that is not the point's or expired, any other 4xx for bad input, 5xx hiding its cause.
fn document_access(op: &mut Operation, method: &Method, path: &str) {
    let token = |kind: TokenKind| match kind {
        TokenKind::Api => SecurityRequirement::new("api_token", Vec::<String>::new()),
        TokenKind::Worker => SecurityRequirement::new("worker_token", Vec::<String>::new()),
    };
    let (open, locked) = (need(method, path, false), need(method, path, true));
    op.security = Some(match (open, locked) {
        (Need::Token(kind), _) => vec![token(kind)],
        (Need::Nothing, Need::Token(kind)) => vec![SecurityRequirement::default(), token(kind)],
        (Need::Nothing, Need::Nothing) => vec![],
    });
    let error = |about: &str| {
        ResponseBuilder::new()
            .description(about)
            .content("application/json", ContentBuilder::new().schema(Some(Ref::from_schema_name("ErrorBody"))).build())
            .build()
    };
    let mut refusals = vec![("4XX", "Refused, changing nothing: the body names the bad field and what it allows")];
    if locked != Need::Nothing {
        refusals.push(("401", "No token, or not the one this route needs"));
    }
    if path.starts_with("/api/worker/points/") {
        refusals.push(("409", "The lease is not the point's current one"));
        refusals.push(("410", "The point's lease expired"));
    }
    if path.starts_with("/api/") {
        refusals.push(("5XX", "An internal error, logged; the body hides its cause"));
    } else if dashboard::PAGES.contains(&path) {
        // A page's query is the browser's to read.
        refusals.clear();
    } else {
        refusals = vec![("400", "A query parameter the route does not take: the body names it")];
    }
    for (status, about) in refusals {
        op.responses.responses.entry(status.to_string()).or_insert_with(|| error(about).into());
    }
}

#[cfg(test)]
mod tests {
    use std::collections::BTreeSet;

    use clap::Parser;

    use super::*;

    /// `(METHOD, path)` with axum's `{*rest}` written as OpenAPI's `{rest}`.
    fn key(method: &Method, path: &str) -> (String, String) {
        (method.to_string(), path.replace("{*", "{"))
    }

    /// Every route the app serves is in the document, and every route in the document is served.
    /// A route added to `crate::routes` without a `#[utoipa::path]` attribute listed in `ApiDoc`
    /// fails here, by name.
    #[test]
    fn the_document_lists_exactly_the_routes_of_the_app() {
        let config = crate::Config::parse_from(["yieldsweep-server"]);
        let routes = crate::routes(&config);
        let routed: BTreeSet<_> = routes.listed().iter().map(|(m, p)| key(m, p)).collect();
        assert_eq!(routed.len(), routes.listed().len(), "a route is listed twice");
        let mut doc = document();
        let documented: BTreeSet<_> = doc
            .paths
            .paths
            .iter_mut()
            .flat_map(|(path, item)| operations_mut(item).into_iter().map(|(m, _)| key(&m, path)).collect::<Vec<_>>())
            .collect();
        let undocumented: Vec<String> = routed.difference(&documented).map(|(m, p)| format!("{m} {p}")).collect();
        assert!(
            undocumented.is_empty(),
            "routed but not in /api/openapi.json: {undocumented:?}; give each handler a #[utoipa::path] \
             attribute and list it in openapi::ApiDoc"
        );
        let unrouted: Vec<String> = documented.difference(&routed).map(|(m, p)| format!("{m} {p}")).collect();
        assert!(unrouted.is_empty(), "in /api/openapi.json but not routed: {unrouted:?}");
    }

    /// openapi-spec-validator refused the document for five operation ids used twice (`show`,
    /// `figure_json`, `figure_svg`, `series_csv`, `download`): a generated client's methods
    /// clashed. Every id is unique, and every `$ref` names a schema the document holds.
    #[test]
    fn operation_ids_are_unique_and_every_ref_resolves() {
        let doc = document_json();
        let mut ids = BTreeSet::new();
        for (path, item) in doc["paths"].as_object().unwrap() {
            for (method, op) in item.as_object().unwrap() {
                if let Some(id) = op["operationId"].as_str() {
                    assert!(ids.insert(id.to_string()), "operationId {id} used twice ({method} {path})");
                }
            }
        }
        fn refs<'a>(v: &'a serde_json::Value, out: &mut Vec<&'a str>) {
            match v {
                serde_json::Value::Object(m) => {
                    if let Some(r) = m.get("$ref").and_then(|r| r.as_str()) {
                        out.push(r);
                    }
                    m.values().for_each(|x| refs(x, out));
                }
                serde_json::Value::Array(a) => a.iter().for_each(|x| refs(x, out)),
                _ => {}
            }
        }
        let mut all = Vec::new();
        refs(&doc, &mut all);
        assert!(!all.is_empty());
        for r in all {
            let name =
                r.strip_prefix("#/components/schemas/").unwrap_or_else(|| panic!("a $ref outside the schemas: {r}"));
            assert!(doc["components"]["schemas"][name].is_object(), "$ref {r} resolves to nothing");
        }
        // The error body is flat: an object with `error`, and `field`, `allowed` when they apply.
        let error = &doc["components"]["schemas"]["ErrorBody"];
        assert_eq!(error["required"], serde_json::json!(["error"]), "{error}");
        assert!(error.get("allOf").is_none() && error["properties"]["field"].is_object(), "{error}");
    }

    #[test]
    fn the_document_is_openapi_3_1_with_each_operations_token() {
        let doc = document_json();
        assert!(doc["openapi"].as_str().unwrap().starts_with("3.1"), "{}", doc["openapi"]);
        let security = |path: &str, method: &str| doc["paths"][path][method]["security"].clone();
        let (api, worker) = (serde_json::json!({ "api_token": [] }), serde_json::json!({ "worker_token": [] }));
        assert_eq!(security("/api/worker/lease", "post"), serde_json::json!([worker]));
        assert_eq!(security("/api/sweeps", "post"), serde_json::json!([api]));
        assert_eq!(security("/api/sweeps", "get"), serde_json::json!([{}, api]));
        assert_eq!(security("/healthz", "get"), serde_json::json!([]));
        let lease = &doc["paths"]["/api/worker/lease"]["post"];
        assert_eq!(
            lease["requestBody"]["content"]["application/json"]["schema"]["$ref"],
            "#/components/schemas/LeaseRequest"
        );
        for schema in [
            "Lease",
            "Leases",
            "Heartbeat",
            "ResultReport",
            "Provenance",
            "FailureReport",
            "Release",
            "StatusReply",
            "PointStatus",
            "ErrorBody",
        ] {
            assert!(doc["components"]["schemas"][schema].is_object(), "no schema {schema}");
        }
        let snapshot_query = &doc["paths"]["/api/worker/points/{id}/snapshot"]["put"]["parameters"];
        let names: Vec<&str> = snapshot_query.as_array().unwrap().iter().map(|p| p["name"].as_str().unwrap()).collect();
        assert_eq!(names, ["id", "lease_id", "steps", "strain", "fraction", "series_rows"]);
        let body = &doc["paths"]["/api/sweeps"]["post"]["requestBody"]["content"]["application/json"]["schema"];
        assert_eq!(body["$ref"], "#/components/schemas/SweepSpec");
        let compared = &doc["paths"]["/api/compare"]["get"]["parameters"][0]["schema"];
        assert_eq!(compared["pattern"], COMPARED_IDS);
    }
}
