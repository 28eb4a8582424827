//! A sweep's tags, note and archiving: `PATCH /api/sweeps/{id}` with `{"tags": [...], "note":
//! "...", "archived": true|false}`, each optional. The rules of a tag (also those of the list's
//! `?tag=`) and of a note are here; a refusal names the field and what it allows, and writes
//! nothing.

use axum::body::Bytes;
use axum::extract::{Path, State};
use axum::Json;
use serde::Deserialize;

use crate::db::now_ms;
use crate::error::ApiError;
use crate::events::Event;
use crate::expand::{parse_body, SpecError};
use crate::routes::Routes;
use crate::sweeps::{parse_id, summary, Summary};
use crate::AppState;

/// A tag is 1 to this many characters.
pub const TAG_MAX_CHARS: usize = 40;
/// A sweep has at most this many tags (after duplicates are collapsed).
pub const MAX_TAGS: usize = 20;
/// A note is at most this many bytes of UTF-8 (4 KiB).
pub const NOTE_MAX_BYTES: usize = 4096;
const TAG_ALLOWED: &str = "1-40 characters of A-Z a-z 0-9 _ . : -";

pub fn routes() -> Routes {
    // The body limit is the spec's (`lib.rs`): tags and a note are far smaller.
    Routes::new().patch("/api/sweeps/{id}", edit)
}

/// What a PATCH changes; an absent field stays as it is.
#[derive(Debug, Deserialize, utoipa::ToSchema)]
#[serde(deny_unknown_fields)]
pub struct Edit {
    /// The sweep's tags, replacing the old ones: each 1-40 characters of `A-Z a-z 0-9 _ . : -`,
    /// at most 20, duplicates collapsed (the first kept, in order).
    pub tags: Option<Vec<String>>,
    /// A free-text note, at most 4 KiB of UTF-8 (`""` clears it).
    pub note: Option<String>,
    /// `true` archives the sweep (hidden from the list by default), `false` brings it back.
    pub archived: Option<bool>,
}

/// Checks one tag against the rule; `field` names it in the refusal.
pub fn check_tag(field: &str, tag: &str) -> Result<(), SpecError> {
    let chars = tag.chars().count();
    if chars == 0 || chars > TAG_MAX_CHARS {
        return Err(SpecError::query(
            field,
            format!("a tag is 1 to {TAG_MAX_CHARS} characters, got {chars}"),
            TAG_ALLOWED,
        ));
    }
    if let Some(c) = tag.chars().find(|c| !(c.is_ascii_alphanumeric() || "_.:-".contains(*c))) {
        return Err(SpecError::query(field, format!("a tag may not contain {c:?}"), TAG_ALLOWED));
    }
    Ok(())
}

/// The tags checked one by one, duplicates collapsed, at most [`MAX_TAGS`].
fn check_tags(tags: Vec<String>) -> Result<Vec<String>, SpecError> {
    let mut kept: Vec<String> = Vec::with_capacity(tags.len());
    for (i, tag) in tags.into_iter().enumerate() {
        check_tag(&format!("tags[{i}]"), &tag)?;
        if !kept.contains(&tag) {
            kept.push(tag);
        }
    }
    if kept.len() > MAX_TAGS {
        let reason = format!("a sweep has at most {MAX_TAGS} distinct tags, got {}", kept.len());
        return Err(SpecError::query("tags", reason, &format!("0 to {MAX_TAGS} tags")));
    }
    Ok(kept)
}

fn check_note(note: &str) -> Result<(), SpecError> {
    if note.len() > NOTE_MAX_BYTES {
        let reason = format!("a note is at most {NOTE_MAX_BYTES} bytes of UTF-8, got {}", note.len());
        return Err(SpecError::query("note", reason, &format!("0 to {NOTE_MAX_BYTES} bytes")));
    }
    Ok(())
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
            "an object of tags (strings), note (a string), archived (a boolean)",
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
    let tags = edit.tags.map(check_tags).transpose()?;
    if let Some(note) = &edit.note {
        check_note(note)?;
    }
    summary(&state.db.read, id).await?;
    let tags_json = tags.map(|t| serde_json::to_string(&t)).transpose().map_err(anyhow::Error::from)?;
    sqlx::query(
        "UPDATE sweeps SET tags_json = COALESCE(?, tags_json), note = COALESCE(?, note),
             archived_at = CASE WHEN ? IS NULL THEN archived_at WHEN ? THEN COALESCE(archived_at, ?) END
         WHERE id = ?",
    )
    .bind(tags_json)
    .bind(edit.note)
    .bind(edit.archived)
    .bind(edit.archived)
    .bind(now_ms())
    .bind(id)
    .execute(&state.db.write)
    .await?;
    state.events.send(Event::SweepChanged { sweep_id: id, deleted: false });
    Ok(Json(summary(&state.db.read, id).await?))
}
