//! Deleting a sweep (`DELETE /api/sweeps/{id}`): the sweep goes, and the points no other sweep
//! uses, with everything stored for them (partial series, maps, snapshot rows, and the files
//! under the data directory: snapshot, kept final state, end state, final snapshot); the points
//! it shares stay, results and all. A point it alone uses that is still leased is cancelled in
//! the same transaction, so its worker's next heartbeat or report is refused (404, the point is
//! gone) and never stored.
//!
//! Links between points decide the rest. An extension that belongs to no sweep goes with the
//! point it extends. A point that a kept point starts from (`after_point`, a chain) or extends
//! (`extends_point`) is kept too: the kept point needs its end state or final snapshot, or names
//! it. Once no waiting point starts from a kept point, its end state is no longer handed on.

use std::collections::{HashMap, HashSet};

use sqlx::SqlitePool;

use crate::http::error::ApiError;
use crate::store::points::{self, Changed};
use crate::store::status::PointStatus;

/// A point's links: the point it starts from, the one it extends, and whether a sweep other
/// than the one deleted uses it, and that one.
#[derive(sqlx::FromRow)]
struct Links {
    id: i64,
    after: Option<i64>,
    extends: Option<i64>,
    in_other_sweep: bool,
    in_this_sweep: bool,
}

/// The points to remove with sweep `id`: its own points and the extensions of them that belong
/// to no sweep, less every point a kept point links to (until nothing changes).
fn to_remove(links: &HashMap<i64, Links>) -> HashSet<i64> {
    // Grows each round, so the rounds end.
    let mut keep: HashSet<i64> = HashSet::new();
    loop {
        let mut remove: HashSet<i64> = links
            .iter()
            .filter(|(id, l)| l.in_this_sweep && !l.in_other_sweep && !keep.contains(id))
            .map(|(id, _)| *id)
            .collect();
        loop {
            let orphans: Vec<i64> = links
                .iter()
                .filter(|(id, l)| !l.in_this_sweep && !l.in_other_sweep && !remove.contains(id) && !keep.contains(id))
                .filter(|(_, l)| l.extends.is_some_and(|e| remove.contains(&e)))
                .map(|(id, _)| *id)
                .collect();
            if orphans.is_empty() {
                break;
            }
            remove.extend(orphans);
        }
        let needed: Vec<i64> = links
            .iter()
            .filter(|(id, _)| !remove.contains(id))
            .flat_map(|(_, l)| [l.after, l.extends])
            .flatten()
            .filter(|p| remove.contains(p))
            .collect();
        if needed.is_empty() {
            return remove;
        }
        keep.extend(needed);
    }
}

/// What deleting a sweep took from the tables.
#[derive(Debug)]
pub struct Removal {
    /// The points removed.
    pub removed: Vec<i64>,
    /// Of those, the leased ones, cancelled first.
    pub cancelled: Vec<Changed>,
    /// Kept points whose end state is no longer handed on: no waiting point starts from them.
    pub done_with: Vec<i64>,
    /// The sweep's points that another sweep uses (kept).
    pub shared: usize,
    /// Points that only this sweep used, kept because a kept point starts from or extends them.
    pub linked: usize,
}

/// Deletes sweep `id` and the points [`to_remove`] gives, with their partial series, maps and
/// snapshot rows, in one transaction (the files are the caller's to remove, after it); `None`
/// when there is no such sweep.
pub async fn remove_sweep(write: &SqlitePool, id: i64) -> Result<Option<Removal>, ApiError> {
    let mut tx = write.begin().await?;
    let found: Option<(i64,)> =
        sqlx::query_as("SELECT id FROM sweeps WHERE id = ?").bind(id).fetch_optional(&mut *tx).await?;
    if found.is_none() {
        return Ok(None);
    }
    let rows: Vec<Links> = sqlx::query_as(
        "SELECT p.id, p.after_point AS after, p.extends_point AS extends,
                EXISTS (SELECT 1 FROM sweep_points sp WHERE sp.point_id = p.id AND sp.sweep_id != ?1) AS in_other_sweep,
                EXISTS (SELECT 1 FROM sweep_points sp WHERE sp.point_id = p.id AND sp.sweep_id = ?1) AS in_this_sweep
         FROM points p",
    )
    .bind(id)
    .fetch_all(&mut *tx)
    .await?;
    let links: HashMap<i64, Links> = rows.into_iter().map(|l| (l.id, l)).collect();
    let remove = to_remove(&links);
    let mine = links.values().filter(|l| l.in_this_sweep).count();
    let shared = links.values().filter(|l| l.in_this_sweep && l.in_other_sweep).count();
    let removed: Vec<i64> = remove.iter().copied().collect();
    let removed_json = serde_json::to_string(&removed).map_err(anyhow::Error::from)?;
    let cancelled = points::cancel_leased(&mut tx, &removed_json).await?;
    for statement in [
        "DELETE FROM partial_series WHERE point_id IN (SELECT value FROM json_each(?))",
        "DELETE FROM maps WHERE point_id IN (SELECT value FROM json_each(?))",
        "DELETE FROM snapshots WHERE point_id IN (SELECT value FROM json_each(?))",
    ] {
        sqlx::query(statement).bind(&removed_json).execute(&mut *tx).await?;
    }
    sqlx::query("DELETE FROM sweep_points WHERE sweep_id = ?").bind(id).execute(&mut *tx).await?;
    sqlx::query("DELETE FROM points WHERE id IN (SELECT value FROM json_each(?))")
        .bind(&removed_json)
        .execute(&mut *tx)
        .await?;
    sqlx::query("DELETE FROM sweeps WHERE id = ?").bind(id).execute(&mut *tx).await?;
    // Kept points a removed one started from: their end state is handed on no longer once no
    // waiting point starts from them.
    let before: HashSet<i64> = removed.iter().filter_map(|p| links[p].after).filter(|a| !remove.contains(a)).collect();
    let before_json = serde_json::to_string(&before).map_err(anyhow::Error::from)?;
    let done_with: Vec<(i64,)> = sqlx::query_as(
        "UPDATE points SET hand_on = 0 WHERE hand_on = 1 AND id IN (SELECT value FROM json_each(?1))
           AND NOT EXISTS (SELECT 1 FROM points q WHERE q.after_point = points.id AND q.status IN (?2, ?3))
         RETURNING id",
    )
    .bind(&before_json)
    .bind(PointStatus::Queued)
    .bind(PointStatus::Leased)
    .fetch_all(&mut *tx)
    .await?;
    tx.commit().await?;
    let linked = mine - shared - removed.iter().filter(|p| links[p].in_this_sweep).count();
    Ok(Some(Removal { removed, cancelled, done_with: done_with.into_iter().map(|(p,)| p).collect(), shared, linked }))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A point: `(id, after, extends, in another sweep, in this one)`.
    type Point = (i64, Option<i64>, Option<i64>, bool, bool);

    fn links(points: &[Point]) -> HashMap<i64, Links> {
        points
            .iter()
            .map(|&(id, after, extends, in_other_sweep, in_this_sweep)| {
                (id, Links { id, after, extends, in_other_sweep, in_this_sweep })
            })
            .collect()
    }

    fn sorted(set: HashSet<i64>) -> Vec<i64> {
        let mut v: Vec<i64> = set.into_iter().collect();
        v.sort();
        v
    }

    #[test]
    fn shared_points_stay_and_extensions_of_no_sweep_go_with_their_point() {
        // 1 -> 2 a chain of this sweep, 3 shared, 4 an extension of 1 in no sweep, 5 another sweep's.
        let l = links(&[
            (1, None, None, false, true),
            (2, Some(1), None, false, true),
            (3, None, None, true, true),
            (4, None, Some(1), false, false),
            (5, None, None, true, false),
        ]);
        assert_eq!(sorted(to_remove(&l)), [1, 2, 4]);
    }

    #[test]
    fn a_point_a_kept_point_starts_from_or_extends_stays_and_so_do_its_own_links() {
        // 6, another sweep's, extends 1: 1 stays; its extension 4 of no sweep with it.
        let l = links(&[
            (1, None, None, false, true),
            (2, Some(1), None, false, true),
            (4, None, Some(1), false, false),
            (6, None, Some(1), true, false),
        ]);
        assert_eq!(sorted(to_remove(&l)), [2]);
        // 7, another sweep's, starts from 2: 2 stays, and 1, which 2 starts from.
        let l =
            links(&[(1, None, None, false, true), (2, Some(1), None, false, true), (7, Some(2), None, true, false)]);
        assert_eq!(sorted(to_remove(&l)), Vec::<i64>::new());
        // An extension of no sweep that a kept point extends stays, with the point it extends.
        let l =
            links(&[(1, None, None, false, true), (4, None, Some(1), false, false), (8, None, Some(4), true, false)]);
        assert_eq!(sorted(to_remove(&l)), Vec::<i64>::new());
    }
}
