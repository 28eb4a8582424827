//! The browser dashboard: the static files of `web/`, embedded in the binary at compile time
//! (`rust-embed`), so a running server needs nothing on disk or from the network to show it.
//!
//! Pages are client-side: `/`, `/submit`, `/sweeps/{id}`, `/points/{id}` and `/compare` all answer the same
//! `index.html`, whose script reads the path and asks the JSON API for the data. Everything else
//! of `web/` is under `/assets/`. The example sweep specs of `examples/sweeps/`, which the submit
//! form starts from, are embedded too: `/examples` lists them, `/examples/{file}` is one.

use axum::extract::Path;
use axum::http::{header, StatusCode};
use axum::response::{IntoResponse, Response};
use axum::Json;
use rust_embed::Embed;
use serde_json::{json, Value};

use crate::http::routes::Routes;

#[derive(Embed)]
#[folder = "../web/"]
struct Assets;

#[derive(Embed)]
#[folder = "../examples/sweeps/"]
struct Examples;

/// The pages, each `index.html` (the OpenAPI document lists them from here).
pub const PAGES: [&str; 5] = ["/", "/submit", "/sweeps/{id}", "/points/{id}", "/compare"];

pub fn routes() -> Routes {
    PAGES
        .into_iter()
        .fold(Routes::new(), |routes, path| routes.get(path, page))
        .get("/assets/{*path}", asset)
        .get("/examples", examples)
        .get("/examples/{file}", example)
}

async fn page() -> Response {
    file("index.html")
}

#[utoipa::path(get, path = "/assets/{path}", tag = "dashboard",
    params(("path" = String, Path, description = "A file of `web/`")),
    responses(
        (status = 200, description = "The file, typed by its extension"),
        (status = 404, description = "No such file")))]
async fn asset(Path(path): Path<String>) -> Response {
    file(&path)
}

/// `[{file, name, scene}]` of every example spec, drafts (small, quick) first.
#[utoipa::path(get, path = "/examples", tag = "dashboard",
    responses((status = 200, description = "`[{file, name, scene}]` of every example sweep spec", body = Vec<Object>)))]
async fn examples() -> Json<Vec<Value>> {
    let mut files: Vec<String> = Examples::iter().filter(|f| f.ends_with(".json")).map(|f| f.into_owned()).collect();
    files.sort_by_key(|f| (!f.contains(".draft."), f.clone()));
    Json(
        files
            .into_iter()
            .map(|file| {
                let spec: Value =
                    Examples::get(&file).and_then(|f| serde_json::from_slice(&f.data).ok()).unwrap_or_default();
                json!({ "file": file, "name": spec["name"], "scene": spec["scene"] })
            })
            .collect(),
    )
}

#[utoipa::path(get, path = "/examples/{file}", tag = "dashboard",
    params(("file" = String, Path, description = "A `file` of `/examples`")),
    responses((status = 200, description = "The example sweep spec", body = Object),
              (status = 404, description = "No such example", content_type = "text/plain", body = String)))]
async fn example(Path(file): Path<String>) -> Response {
    match Examples::get(&file) {
        Some(f) => ([(header::CONTENT_TYPE, "application/json")], f.data).into_response(),
        None => (StatusCode::NOT_FOUND, format!("no example {file}")).into_response(),
    }
}

fn file(path: &str) -> Response {
    match Assets::get(path) {
        Some(f) => {
            ([(header::CONTENT_TYPE, content_type(path)), (header::CACHE_CONTROL, "no-cache")], f.data).into_response()
        }
        None => (StatusCode::NOT_FOUND, format!("no asset {path}")).into_response(),
    }
}

/// The content type of each kind of file `web/` holds; anything else is served as bytes.
fn content_type(path: &str) -> &'static str {
    match path.rsplit_once('.').map(|(_, ext)| ext) {
        Some("html") => "text/html; charset=utf-8",
        Some("js") => "text/javascript; charset=utf-8",
        Some("css") => "text/css; charset=utf-8",
        Some("json") => "application/json",
        Some("svg") => "image/svg+xml",
        Some("png") => "image/png",
        Some("md") | Some("d3") | Some("plot") => "text/plain; charset=utf-8",
        _ => "application/octet-stream",
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_page_script_and_style_is_embedded_with_its_type() {
        for path in ["index.html", "app.js", "style.css", "vendor/d3-7.9.2.min.js", "vendor/plot-0.6.17.umd.min.js"] {
            assert!(Assets::get(path).is_some(), "{path} is not embedded");
        }
        assert!(Examples::iter().count() >= 2, "no example sweep spec embedded");
        for file in Examples::iter().filter(|f| f.ends_with(".json")) {
            let spec: Value = serde_json::from_slice(&Examples::get(&file).unwrap().data).unwrap();
            assert!(spec["scene"].is_string(), "{file} has no scene");
        }
        assert_eq!(content_type("app.js"), "text/javascript; charset=utf-8");
        assert_eq!(content_type("vendor/LICENSE.d3"), "text/plain; charset=utf-8");
    }
}
