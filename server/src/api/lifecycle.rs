//! A sweep's tags, note and archiving: `PATCH /api/sweeps/{id}` with `{"tags": [...], "note":
//! "...", "archived": true|false}`, each optional. The rules of a tag (also those of the list's
//! `?tag=`) and of a note are the store's (`crate::store::tags`); a refusal names the field and
//! what it allows, and writes nothing. `null` clears tags or a note, as in a JSON merge patch.

use axum::body::Bytes;
use axum::extract::{Path, State};
use axum::Json;
use serde::Deserialize;

use crate::db::now_ms;
use crate::expand::{parse_body, SpecError};
use crate::http::body_limit::BodyLimit;
use crate::http::error::ApiError;
use crate::http::events::Event;
use crate::http::routes::{parse_id, Routes};
use crate::store::sweeps::{self, summary, Summary};
use crate::store::tags::{check_note, check_tags, MAX_TAGS, NOTE_MAX_BYTES};
use crate::AppState;

/// The most a PATCH body takes: 20 tags of 40 characters and a note of 4 KiB, escaped, fit.
const BODY_MAX_KIB: usize = 16;

pub fn routes() -> Routes {
    // A limit of its own, so that a refusal names what a PATCH takes, not a sweep spec's flag.
    let limit = BodyLimit {
        bytes: BODY_MAX_KIB * 1024,
        named: format!("{BODY_MAX_KIB} KiB (a PATCH: at most {MAX_TAGS} tags and a note of {NOTE_MAX_BYTES} bytes)")
            .into(),
    };
    Routes::new().patch("/api/sweeps/{id}", edit).body_limit(limit)
}

/// What a PATCH changes; an absent field stays as it is, and `null` clears tags or a note (as in
/// a JSON merge patch, RFC 7396).
#[derive(Debug, Deserialize, utoipa::ToSchema)]
#[serde(deny_unknown_fields)]
pub struct Edit {
    /// The sweep's tags, replacing the old ones: each 1-40 characters of `A-Z a-z 0-9 _ . : -`,
    /// at most 20, duplicates collapsed (the first kept, in order); `null` or `[]` clears them.
    #[serde(default, deserialize_with = "present")]
    #[schema(value_type = Option<Vec<String>>)]
    pub tags: Option<Option<Vec<String>>>,
    /// A free-text note, at most 4 KiB of UTF-8 without NUL characters; `null` or `""` clears it.
    #[serde(default, deserialize_with = "present")]
    #[schema(value_type = Option<String>)]
    pub note: Option<Option<String>>,
    /// `true` archives the sweep (hidden from the list by default), `false` brings it back
    /// (`null` is refused: it is neither).
    #[serde(default, deserialize_with = "present")]
    #[schema(value_type = Option<bool>)]
    pub archived: Option<Option<bool>>,
}

/// A field that is present: `Some(None)` for `null`, `Some(Some(v))` for a value (an absent one
/// stays `None` by `#[serde(default)]`).
fn present<'de, T: Deserialize<'de>, D: serde::Deserializer<'de>>(d: D) -> Result<Option<Option<T>>, D::Error> {
    Option::<T>::deserialize(d).map(Some)
}

/// The body as an [`Edit`], a refusal naming the field that does not fit.
fn parse_edit(body: &[u8]) -> Result<Edit, SpecError> {
    let value = parse_body(body)?;
    serde_path_to_error::deserialize(value).map_err(|e| {
        let field = e.path().to_string();
        let field = if field == "." { String::new() } else { field };
        SpecError::query(
            &field,
            e.into_inner().to_string(),
            "an object of tags (strings, or null to clear), note (a string, or null to clear), archived (a boolean)",
        )
    })
}

#[utoipa::path(patch, path = "/api/sweeps/{id}", tag = "sweeps",
    params(("id" = i64, Path, description = "The sweep's id")),
    request_body = Edit,
    responses((status = 200, description = "The sweep with its new tags, note and archive time", body = Summary)))]
async fn edit(State(state): State<AppState>, Path(id): Path<String>, body: Bytes) -> Result<Json<Summary>, ApiError> {
    let id = parse_id("sweep", &id)?;
    let edit = parse_edit(&body)?;
    let tags = edit.tags.map(|t| check_tags(t.unwrap_or_default())).transpose()?;
    let note = edit.note.map(Option::unwrap_or_default);
    let archived = match edit.archived {
        Some(None) => {
            return Err(SpecError::query("archived", "null is neither archived nor not", "true or false").into())
        }
        Some(Some(a)) => Some(a),
        None => None,
    };
    if let Some(note) = &note {
        check_note(note)?;
    }
    summary(&state.db.read, id).await?;
    let tags_json = tags.map(|t| serde_json::to_string(&t)).transpose().map_err(anyhow::Error::from)?;
    sweeps::edit(&state.db.write, id, tags_json, note, archived, now_ms()).await?;
    state.events.send(Event::SweepChanged { sweep_id: id, deleted: false });
    Ok(Json(summary(&state.db.read, id).await?))
}
