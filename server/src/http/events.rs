//! Server-sent events: point progress and completions, sweeps finishing, edited or deleted, for the dashboard
//! and `curl -N .../api/events`.

use std::convert::Infallible;
use std::time::Duration;

use axum::extract::State;
use axum::response::sse::{Event as SseEvent, KeepAlive, Sse};
use serde::Serialize;
use tokio::sync::broadcast;
use tokio_stream::wrappers::BroadcastStream;
use tokio_stream::{Stream, StreamExt};

use crate::http::routes::Routes;
use crate::store::status::{PointStatus, SweepStatus};
use crate::AppState;

/// What the server announces. Serialised with a `type` tag; the SSE event name is the same tag.
#[derive(Debug, Clone, Serialize, utoipa::ToSchema)]
#[serde(tag = "type", rename_all = "snake_case")]
pub enum Event {
    /// A point changed status or reported progress.
    Point { point_id: i64, status: PointStatus, progress: f64, attempts: i64 },
    /// Every point of a sweep reached a final status (done, failed or cancelled).
    Sweep { sweep_id: i64, status: SweepStatus },
    /// A sweep's tags, note or archive time changed, or (`deleted`) it was deleted.
    SweepChanged { sweep_id: i64, deleted: bool },
}

impl Event {
    fn name(&self) -> &'static str {
        match self {
            Event::Point { .. } => "point",
            Event::Sweep { .. } => "sweep",
            Event::SweepChanged { .. } => "sweep_changed",
        }
    }
}

/// The broadcast channel; a slow listener misses events rather than slowing the server.
#[derive(Debug, Clone)]
pub struct Events(broadcast::Sender<Event>);

impl Default for Events {
    fn default() -> Self {
        Events(broadcast::channel(1024).0)
    }
}

impl Events {
    pub fn send(&self, event: Event) {
        // No listener is not an error.
        let _ = self.0.send(event);
    }

    pub fn subscribe(&self) -> broadcast::Receiver<Event> {
        self.0.subscribe()
    }
}

pub fn routes() -> Routes {
    Routes::new().get("/api/events", stream)
}

#[utoipa::path(get, path = "/api/events", tag = "service",
    params(
        ("token" = Option<String>, Query,
         description = "The API token, for a browser's `EventSource` (with `--lock-reads`)")),
    responses(
        (status = 200,
         description = "Server-sent events, each named by its `type`, with the event as JSON data",
         content_type = "text/event-stream", body = Event)))]
async fn stream(State(state): State<AppState>) -> Sse<impl Stream<Item = Result<SseEvent, Infallible>>> {
    let events = BroadcastStream::new(state.events.subscribe()).filter_map(|e| {
        let e = e.ok()?;
        Some(Ok(SseEvent::default().event(e.name()).json_data(&e).expect("events serialise")))
    });
    Sse::new(events).keep_alive(KeepAlive::new().interval(Duration::from_secs(15)))
}
