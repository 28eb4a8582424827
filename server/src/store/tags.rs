//! The rules of a sweep's tags and note, which the store keeps (`tags_json`, `note`): a tag is
//! 1-40 characters of `A-Z a-z 0-9 _ . : -` (also the rule of the list's `?tag=`), a sweep has
//! at most 20 distinct tags, a note at most 4 KiB. A refusal names the field and what it allows.

use crate::expand::SpecError;

/// A tag is 1 to this many characters.
pub const TAG_MAX_CHARS: usize = 40;
/// A sweep has at most this many tags (after duplicates are collapsed).
pub const MAX_TAGS: usize = 20;
/// A note is at most this many bytes of UTF-8 (4 KiB).
pub const NOTE_MAX_BYTES: usize = 4096;
const TAG_ALLOWED: &str = "1-40 characters of A-Z a-z 0-9 _ . : -";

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
pub fn check_tags(tags: Vec<String>) -> Result<Vec<String>, SpecError> {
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

pub fn check_note(note: &str) -> Result<(), SpecError> {
    if note.contains('\0') {
        return Err(SpecError::query("note", "a note may not contain NUL (U+0000)", "text without NUL characters"));
    }
    if note.len() > NOTE_MAX_BYTES {
        let reason = format!("a note is at most {NOTE_MAX_BYTES} bytes of UTF-8, got {}", note.len());
        return Err(SpecError::query("note", reason, &format!("0 to {NOTE_MAX_BYTES} bytes")));
    }
    Ok(())
}
