//! A sweep's done points as the science reads them: its scene, and each done point's spec,
//! scalars and (for a figure that draws them) series.

use serde_json::{json, Value};
use yieldsweep_core::analysis::sweep::PointRow;
use yieldsweep_core::observe::SeriesRow;
use yieldsweep_core::outcome::Scalar;
use yieldsweep_core::spec::SceneKind;
use yieldsweep_figure::scenes::{self, FigurePoint};

use crate::http::error::ApiError;
use crate::store::status::PointStatus;
use crate::store::sweeps::{self, summary};
use crate::AppState;

/// A sweep's scene (from its stored spec) and its done points, with their series when `for_figure`
/// and the scene's figure draws them.
pub(crate) async fn done_points(
    state: &AppState,
    sweep_id: i64,
    for_figure: bool,
) -> Result<(SceneKind, Vec<FigurePoint>), ApiError> {
    summary(&state.db.read, sweep_id).await?;
    let spec_json = sweeps::spec_json(&state.db.read, sweep_id).await?;
    let spec: Value = serde_json::from_str(&spec_json).map_err(anyhow::Error::from)?;
    let scene: SceneKind = serde_json::from_value(spec.get("scene").cloned().unwrap_or(json!("steady_state")))
        .map_err(anyhow::Error::from)?;
    let with_series = for_figure && scenes::draws_series(scene);
    let rows: Vec<(i64, String, Option<String>, Option<String>)> = sqlx::query_as(
        "SELECT p.id, p.spec_json, p.result_json, CASE WHEN ? THEN p.series_json END FROM sweep_points sp
         JOIN points p ON p.id = sp.point_id WHERE sp.sweep_id = ? AND p.status = ? ORDER BY sp.position",
    )
    .bind(with_series)
    .bind(sweep_id)
    .bind(PointStatus::Done)
    .fetch_all(&state.db.read)
    .await?;
    let mut points = Vec::with_capacity(rows.len());
    for (id, spec, result, series) in rows {
        let spec = crate::store::points::stored_spec(&spec)?;
        let result: Value = result
            .as_deref()
            .map(serde_json::from_str)
            .transpose()
            .map_err(anyhow::Error::from)?
            .unwrap_or(Value::Null);
        let scalars: Vec<Scalar> =
            serde_json::from_value(result.get("scalars").cloned().unwrap_or(json!([]))).map_err(anyhow::Error::from)?;
        let series: Vec<SeriesRow> =
            series.as_deref().map(serde_json::from_str).transpose().map_err(anyhow::Error::from)?.unwrap_or_default();
        points.push(FigurePoint { id, spec, scalars, series });
    }
    Ok((scene, points))
}

pub(crate) fn rows(points: &[FigurePoint]) -> Vec<PointRow<'_>> {
    points.iter().map(|p| PointRow { spec: &p.spec, scalars: &p.scalars }).collect()
}
