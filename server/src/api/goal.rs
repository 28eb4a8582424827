//! `GET /api/sweeps/{id}/goal`: a goal sweep's progress ([`crate::views::goal`]): where its goal
//! stands, each alpha group's history of error against core-hours, its rounds, and the panel the
//! dashboard draws from them.

use axum::extract::{Path, State};
use axum::Json;
use serde_json::Value;

use yieldsweep_core::spec::PointSpec;

use crate::expand::expand;
use crate::http::error::ApiError;
use crate::http::routes::{parse_id, Routes};
use crate::science::cost::Rates;
use crate::science::goals::seconds_of;
use crate::store::{rounds, sweeps};
use crate::views::goal::{goal_view, GoalView};
use crate::AppState;

pub fn routes() -> Routes {
    Routes::new().get("/api/sweeps/{id}/goal", goal)
}

#[utoipa::path(get, path = "/api/sweeps/{id}/goal", tag = "sweeps",
    params(("id" = i64, Path, description = "The sweep's id")),
    responses(
        (status = 200, description = "The goal's standing, each alpha group's history (error, bound and value \
            against the sweep's done points and the core-hours they took at the rates measured now, and the round), the rounds with the core-hours spent when \
            each was planned, and the history as a figure panel; 404 for a sweep without a goal", body = GoalView)))]
async fn goal(State(state): State<AppState>, Path(id): Path<String>) -> Result<Json<GoalView>, ApiError> {
    let id = parse_id("sweep", &id)?;
    sweeps::summary(&state.db.read, id).await?;
    let Some(standing) = rounds::goal(&state.db.read, id).await? else {
        return Err(ApiError::Absent(format!("sweep {id} has no goal: it is a grid, not a goal sweep")));
    };
    let spec: Value =
        serde_json::from_str(&sweeps::spec_json(&state.db.read, id).await?).map_err(anyhow::Error::from)?;
    // The stored spec expanded when it was submitted; the groups are its alpha axis's values.
    let goal = expand(&spec, state.config.max_points).ok().and_then(|s| s.goal);
    let (groups, name) = goal.map_or((Vec::new(), String::new()), |g| (g.group_labels(), g.name));
    let mut history = rounds::history(&state.db.read, id).await?;
    // Each row's done points priced at the rates measured now: `spent[k]`, core-hours of the first k.
    let rates = Rates::measure(&state.db.read).await?;
    let mut spent = vec![0.0];
    for (spec, result) in rounds::done_in_order(&state.db.read, id).await? {
        let spec: PointSpec = serde_json::from_str(&spec).map_err(anyhow::Error::from)?;
        let result: Option<Value> =
            result.as_deref().map(serde_json::from_str).transpose().map_err(anyhow::Error::from)?;
        let seconds = seconds_of(&spec, result.as_ref(), &rates).unwrap_or_default();
        spent.push(spent[spent.len() - 1] + seconds / 3600.0);
    }
    for row in &mut history {
        row.core_hours = spent[(row.done_points.max(0) as usize).min(spent.len() - 1)];
    }
    let rounds = rounds::rounds_of(&state.db.read, id).await?;
    Ok(Json(goal_view(standing, &groups, &name, history, rounds)))
}
