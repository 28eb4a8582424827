//! The yieldsweep sweep service: an axum app over a SQLite database that accepts sweeps,
//! expands them into points, leases the points to worker processes and serves the results.
//!
//! [`app`] builds the whole router from an [`AppState`], so tests drive it in-process;
//! [`serve`] is what the binary runs: open the database, listen, spawn local workers.

pub mod api;
pub mod config;
pub mod db;
pub mod expand;
pub mod http;
pub mod local_workers;
pub mod openapi;
pub mod science;
pub mod store;
pub mod views;
pub mod worker_api;

use std::sync::Arc;

use anyhow::Context;
use axum::http::Request;
use axum::middleware::{from_fn, from_fn_with_state};
use axum::Router;
use tower_http::trace::TraceLayer;

pub use config::Config;
use db::Db;
use http::auth::{self, Tokens};
use http::events::Events;
use http::metrics::{self, Metrics};
use http::routes::Routes;
use http::{dashboard, query};
use worker_api::lease;

/// What every handler shares.
#[derive(Debug, Clone)]
pub struct AppState {
    pub config: Arc<Config>,
    pub db: Db,
    pub events: Events,
    pub tokens: Arc<Tokens>,
    pub metrics: Arc<Metrics>,
    /// Workers that asked for points lately (batch leases take a fair share of the queue).
    pub live_workers: Arc<lease::LiveWorkers>,
    /// When this server opened its database, Unix ms: a lease its worker has not renewed since
    /// was lost to the restart, and its expiry spends no attempt (`store::points::expire`).
    pub started_at: i64,
}

impl AppState {
    /// Opens the database in `config.data_dir` (creating it), applies migrations and ensures
    /// the access tokens (see [`Tokens::ensure`]); also returns the lines about the tokens that
    /// the server prints at start.
    pub async fn open_noting(config: Config) -> anyhow::Result<(AppState, Vec<String>)> {
        std::fs::create_dir_all(&config.data_dir)
            .with_context(|| format!("creating data directory {}", config.data_dir.display()))?;
        let (tokens, notes) = Tokens::ensure(&config)?;
        let db = Db::open(&config.database_path()).await?;
        let state = AppState {
            config: Arc::new(config),
            db,
            events: Events::default(),
            tokens: Arc::new(tokens),
            metrics: Arc::default(),
            live_workers: Arc::default(),
            started_at: db::now_ms(),
        };
        Ok((state, notes))
    }

    /// [`AppState::open_noting`] without the notes.
    pub async fn open(config: Config) -> anyhow::Result<AppState> {
        Ok(AppState::open_noting(config).await?.0)
    }
}

/// Every route of the app, each listed (the OpenAPI document is checked against the list), with
/// the body limits of their own: `--max-spec-kib` for the sweeps API, `--max-snapshot-mib` for
/// the worker's uploads.
pub fn routes(config: &Config) -> Routes {
    let upload_limit = config.upload_limit();
    Routes::new()
        .merge(dashboard::routes())
        .get("/healthz", healthz)
        .merge(api::routes(config.spec_limit()))
        .merge(worker_api::routes(upload_limit))
        .merge(http::events::routes())
        .merge(metrics::routes())
        .merge(openapi::routes())
}

#[utoipa::path(get, path = "/healthz", tag = "service",
    responses((status = 200, description = "The server is up", content_type = "text/plain", body = String)))]
async fn healthz() -> &'static str {
    "ok"
}

/// The whole HTTP app: [`routes`], and for every request, outermost first: the Host check and
/// the security headers (`http::security::guard`), the response counter of `/metrics`, the request log
/// (path only: a query may hold the event stream's token), the token guard (`auth::guard`,
/// before any body is read), the body limits (the routes' own, `--max-body-mib` for the rest:
/// worker results carry series and maps; over one, a JSON 413), then the query guard
/// (`query::guard`: a parameter the route does not declare is a 400), and every 4xx of the API
/// given the error body (`http::error::json_refusals`: axum's extractors refuse in text).
pub fn app(state: AppState) -> Router {
    let trace = TraceLayer::new_for_http()
        .make_span_with(|r: &Request<_>| tracing::info_span!("http", method = %r.method(), path = r.uri().path()));
    let router =
        routes(&state.config).into_router().layer(from_fn(query::guard)).layer(from_fn(http::error::json_refusals));
    state
        .config
        .body_limit()
        .apply(router)
        .layer(from_fn_with_state(state.clone(), auth::guard))
        .layer(trace)
        .layer(from_fn_with_state(state.clone(), metrics::count_responses))
        .layer(from_fn_with_state(state.clone(), http::security::guard))
        .with_state(state)
}

/// Runs the service until SIGINT or SIGTERM: listens on `config.bind`, prints the URL on stdout,
/// spawns local workers; on the signal, stops the workers first (they release their points over
/// HTTP), then the server.
pub async fn serve(config: Config) -> anyhow::Result<()> {
    let worker_count = config.workers.unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()));
    let worker_bin =
        if worker_count > 0 { Some(local_workers::worker_binary(config.worker_bin.clone())?) } else { None };
    let (state, token_notes) = AppState::open_noting(config).await?;
    let listener = tokio::net::TcpListener::bind(state.config.bind)
        .await
        .with_context(|| format!("binding {}", state.config.bind))?;
    let url = format!("http://{}", listener.local_addr()?);
    let stop_signal = shutdown_signal()?;
    println!(
        "yieldsweep-server listening on {url} (dashboard and API; {worker_count} local workers; database {})",
        state.config.database_path().display()
    );
    // After the URL line, which scripts and tests read first.
    for note in token_notes {
        println!("{note}");
    }
    if state.config.lock_reads {
        println!("reads are locked: the API, CSV, figures, events and /metrics need the API token");
    }
    tokio::spawn(lease::expiry_loop(state.clone()));
    tokio::spawn(science::goals::advance_loop(state.clone()));
    let worker_token = state.tokens.worker.secret().clone();
    let workers =
        worker_bin.map(|bin| local_workers::LocalWorkers::spawn(bin, url.clone(), worker_count, worker_token));
    let shutdown = async move {
        stop_signal.await;
        tracing::info!("shutting down: stopping local workers");
        if let Some(w) = workers {
            w.stop().await;
        }
    };
    axum::serve(listener, app(state)).with_graceful_shutdown(shutdown).await?;
    Ok(())
}

/// SIGINT or SIGTERM. The handlers are installed when this is called, not when it is first
/// awaited: a signal sent right after the URL is printed must stop the server cleanly, not kill it.
fn shutdown_signal() -> anyhow::Result<impl std::future::Future<Output = ()>> {
    use tokio::signal::unix::{signal, SignalKind};
    let mut term = signal(SignalKind::terminate()).context("installing the SIGTERM handler")?;
    let mut int = signal(SignalKind::interrupt()).context("installing the SIGINT handler")?;
    Ok(async move {
        tokio::select! {
            _ = int.recv() => {}
            _ = term.recv() => {}
        }
    })
}
