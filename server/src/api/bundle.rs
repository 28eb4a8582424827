//! A whole sweep in one request: `GET /api/sweeps/{id}/series.csv` (every point's series in long
//! format) and `GET /api/sweeps/{id}/bundle.zip` (what a paper's data supplement needs: the spec,
//! `results.csv`, the fits, the series, the maps as `.npy`, provenance and the figure).
//!
//! Both are streamed, never built in memory: a blocking task writes the body into a
//! [`BodyWriter`], which hands it to the response in chunks of [`CHUNK_BYTES`] over a channel of
//! [`QUEUED_CHUNKS`], so a slow client holds the writer back. The task reads the database a piece
//! at a time (one point's series, one map), so at most one map and one point's series are held,
//! besides the chunks queued. The zip is written entry by entry with data descriptors (the
//! `zip` crate's stream writer), the text deflated and the maps stored. Each piece comes from the module that serves it alone
//! (`views::results::results_csv`, `science::fits::fits_value`, `science::fits::figure`,
//! `views::series::series_rows`), so the
//! bundle's files are the routes' bytes.
//!
//! The headers go out once the sweep is found; an error after that aborts the body (logged), so
//! a client sees a truncated transfer rather than a complete-looking file.

use std::io::{self, Write};

use axum::body::{Body, Bytes};
use axum::extract::{Path, State};
use axum::http::header;
use axum::response::{IntoResponse, Response};
use serde_json::{json, Value};
use tokio::runtime::Handle;
use tokio::sync::mpsc;
use tokio_stream::wrappers::ReceiverStream;
use yieldsweep_core::observe::SERIES_COLUMNS;
use yieldsweep_core::SOLVER_VERSION;
use zip::write::SimpleFileOptions;
use zip::{CompressionMethod, ZipWriter};

use crate::db::now_ms;
use crate::http::error::ApiError;
use crate::http::routes::{parse_id, Routes};
use crate::science::fits;
use crate::science::friction::Choice;
use crate::store::sweeps::{self, summary};
use crate::views::{results, series};
use crate::AppState;

pub fn routes() -> Routes {
    Routes::new().get("/api/sweeps/{id}/series.csv", series_csv).get("/api/sweeps/{id}/bundle.zip", bundle_zip)
}

/// The size of the body's chunks (a single larger write, such as a big map, goes as one chunk).
const CHUNK_BYTES: usize = 64 * 1024;
/// Chunks written but not yet sent: how far the writer may run ahead of the client.
const QUEUED_CHUNKS: usize = 4;

/// A point of the sweep: its id, key, solver version and the provenance its worker sent (JSON;
/// none before it was done, or from a worker before provenance).
type SweepPoint = (i64, String, String, Option<String>);

/// The sweep's points in order, or 404 for no such sweep.
async fn sweep_points(state: &AppState, sweep_id: i64) -> Result<Vec<SweepPoint>, ApiError> {
    summary(&state.db.read, sweep_id).await?;
    Ok(sqlx::query_as(
        "SELECT p.id, p.key, p.solver_version, p.provenance_json FROM sweep_points sp JOIN points p ON p.id = sp.point_id
         WHERE sp.sweep_id = ? ORDER BY sp.position",
    )
    .bind(sweep_id)
    .fetch_all(&state.db.read)
    .await?)
}

/// Every point's series: a `point_id` column, then the series columns. Every point's series has
/// the core's `SERIES_COLUMNS`, so their union is those columns and no cell is left empty; a
/// point without a series (queued, or `series_points: 0`) has no rows. A running point gives
/// the rows its heartbeats brought so far, as its own `series.csv` does.
#[utoipa::path(get, path = "/api/sweeps/{id}/series.csv", tag = "sweeps", operation_id = "sweep_series_csv",
    params(("id" = i64, Path, description = "The sweep's id")),
    responses(
        (status = 200, description = "Every point's time series in long format (`point_id` first), streamed a \
         point at a time", content_type = "text/csv", body = String)))]
async fn series_csv(State(state): State<AppState>, Path(id): Path<String>) -> Result<Response, ApiError> {
    let id = parse_id("sweep", &id)?;
    let ids: Vec<i64> = sweep_points(&state, id).await?.into_iter().map(|(p, ..)| p).collect();
    let body = streamed(move |rt, out| write_series(rt, &state, &ids, out));
    Ok(([(header::CONTENT_TYPE, "text/csv; charset=utf-8")], body).into_response())
}

/// The sweep as a zip: the files [`README`] names.
#[utoipa::path(get, path = "/api/sweeps/{id}/bundle.zip", tag = "sweeps",
    params(("id" = i64, Path, description = "The sweep's id")),
    responses(
        (status = 200, description = "The sweep's data supplement, streamed: `README.txt`, `spec.json`, \
         `results.csv`, `fits.json`, `series.csv`, `maps/<point_id>_<name>.npy`, `provenance.json`, \
         `figure.svg`", content_type = "application/zip", body = [u8])))]
async fn bundle_zip(State(state): State<AppState>, Path(id): Path<String>) -> Result<Response, ApiError> {
    let id = parse_id("sweep", &id)?;
    let points = sweep_points(&state, id).await?;
    let body = streamed(move |rt, out| write_bundle(rt, &state, id, &points, out));
    let disposition = format!("attachment; filename=\"sweep-{id}.zip\"");
    Ok(([(header::CONTENT_TYPE, "application/zip".to_string()), (header::CONTENT_DISPOSITION, disposition)], body)
        .into_response())
}

/// What the bundle's `README.txt` says.
const README: &str = "\
This is one sweep of a yieldsweep server, as its API serves it.

README.txt       this file
spec.json        the sweep as submitted (POST /api/sweeps)
results.csv      one row per point: parameters, results with errors (GET /api/sweeps/{id}/results.csv)
fits.json        the sweep-level fits of the done points (GET /api/sweeps/{id}/fits)
series.csv       every point's time series, long format, point_id first (GET /api/sweeps/{id}/series.csv)
maps/            every stored map as float64 .npy, maps/<point_id>_<name>.npy, array axis 0 = x
provenance.json  the server and solver versions, when this was made, each point's id, key, solver version
                 and what made its result (commit, build, CPU and instruction set, host, wall time, site-steps)
figure.svg       the sweep's figure with fits and theory lines (GET /api/sweeps/{id}/figure.svg)
";

fn write_bundle(
    rt: &Handle,
    state: &AppState,
    sweep_id: i64,
    points: &[SweepPoint],
    out: &mut BodyWriter,
) -> anyhow::Result<()> {
    let mut zip = ZipWriter::new_stream(out);
    let options = SimpleFileOptions::default().compression_method(CompressionMethod::Deflated);
    // Maps are float64 fields, which deflate hardly shrinks and slows to ~10 MiB/s: stored.
    let stored = SimpleFileOptions::default().compression_method(CompressionMethod::Stored);
    let entry_with =
        |zip: &mut ZipWriter<_>, name: &str, bytes: &[u8], options: SimpleFileOptions| -> anyhow::Result<()> {
            zip.start_file(name, options)?;
            Ok(zip.write_all(bytes)?)
        };
    let entry = |zip: &mut ZipWriter<_>, name: &str, bytes: &[u8]| entry_with(zip, name, bytes, options);
    entry(&mut zip, "README.txt", README.as_bytes())?;
    let spec = rt.block_on(sweeps::spec_json(&state.db.read, sweep_id))?;
    entry(&mut zip, "spec.json", spec.as_bytes())?;
    entry(&mut zip, "results.csv", &rt.block_on(results::results_csv(state, sweep_id))?)?;
    entry(
        &mut zip,
        "fits.json",
        &serde_json::to_vec_pretty(&rt.block_on(fits::fits_value(state, sweep_id, &Choice::default()))?)?,
    )?;
    zip.start_file("series.csv", options)?;
    let ids: Vec<i64> = points.iter().map(|(id, ..)| *id).collect();
    write_series(rt, state, &ids, &mut zip)?;
    // The names first, then each map alone: never more than one map in memory.
    let maps: Vec<(i64, String)> = rt.block_on(
        sqlx::query_as(
            "SELECT m.point_id, m.name FROM sweep_points sp JOIN maps m ON m.point_id = sp.point_id
             WHERE sp.sweep_id = ? ORDER BY sp.position, m.name",
        )
        .bind(sweep_id)
        .fetch_all(&state.db.read),
    )?;
    for (point, name) in maps {
        let (npy,): (Vec<u8>,) = rt.block_on(
            sqlx::query_as("SELECT npy FROM maps WHERE point_id = ? AND name = ?")
                .bind(point)
                .bind(&name)
                .fetch_one(&state.db.read),
        )?;
        entry_with(&mut zip, &format!("maps/{point}_{name}.npy"), &npy, stored)?;
    }
    let provenance = json!({
        "sweep_id": sweep_id,
        "server_version": env!("CARGO_PKG_VERSION"),
        "solver_version": SOLVER_VERSION,
        // Unix milliseconds, as every time the API gives.
        "made_at": now_ms(),
        "points": points.iter().map(|(id, key, version, made)| {
            let made: Value = made.as_deref().map(serde_json::from_str).transpose()?.unwrap_or(Value::Null);
            Ok(json!({ "point_id": id, "key": key, "solver_version": version, "provenance": made }))
        }).collect::<anyhow::Result<Vec<_>>>()?,
    });
    entry(&mut zip, "provenance.json", &serde_json::to_vec_pretty(&provenance)?)?;
    entry(&mut zip, "figure.svg", rt.block_on(fits::figure(state, sweep_id, &Choice::default()))?.svg().as_bytes())?;
    zip.finish()?;
    Ok(())
}

/// The long series table of `points` into `out`, a point at a time.
fn write_series(rt: &Handle, state: &AppState, points: &[i64], out: &mut impl Write) -> anyhow::Result<()> {
    writeln!(out, "point_id,{}", SERIES_COLUMNS.join(","))?;
    for &id in points {
        for row in rt.block_on(series::series_rows(&state.db.read, id))?.unwrap_or_default() {
            writeln!(out, "{id},{}", series::series_line(&row))?;
        }
    }
    Ok(())
}

/// A response body that `write` produces on a blocking thread (it reads the database through
/// `rt`), sent as it is written.
fn streamed<F>(write: F) -> Body
where
    F: FnOnce(&Handle, &mut BodyWriter) -> anyhow::Result<()> + Send + 'static,
{
    let (tx, rx) = mpsc::channel(QUEUED_CHUNKS);
    let rt = Handle::current();
    tokio::task::spawn_blocking(move || {
        let mut out = BodyWriter { tx, buf: Vec::with_capacity(CHUNK_BYTES) };
        if let Err(e) = write(&rt, &mut out).and_then(|()| Ok(out.flush()?)) {
            // A client that went away is not an error of ours; anything else aborts the body.
            if !out.tx.is_closed() {
                tracing::error!(error = format!("{e:#}"), "streaming a response failed");
                let _ = out.tx.blocking_send(Err(io::Error::other(e.to_string())));
            }
        }
    });
    Body::from_stream(ReceiverStream::new(rx))
}

/// A `Write` into a streamed response body: buffered into chunks, each sent when full (waiting
/// while [`QUEUED_CHUNKS`] are queued).
#[derive(Debug)]
struct BodyWriter {
    tx: mpsc::Sender<io::Result<Bytes>>,
    buf: Vec<u8>,
}

impl Write for BodyWriter {
    fn write(&mut self, data: &[u8]) -> io::Result<usize> {
        self.buf.extend_from_slice(data);
        if self.buf.len() >= CHUNK_BYTES {
            self.flush()?;
        }
        Ok(data.len())
    }

    fn flush(&mut self) -> io::Result<()> {
        if !self.buf.is_empty() {
            let chunk = Bytes::from(std::mem::replace(&mut self.buf, Vec::with_capacity(CHUNK_BYTES)));
            self.tx.blocking_send(Ok(chunk)).map_err(|_| io::Error::new(io::ErrorKind::BrokenPipe, "client gone"))?;
        }
        Ok(())
    }
}
