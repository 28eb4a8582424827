//! A sweep's fits and figure as data, computed from its done points on every request: what
//! `/fits`, `/figure.*`, the bundle and the comparisons serve. For a slip sweep the theories
//! take the friction angles `crate::science::friction` finds.

use serde_json::{json, Value};
use yieldsweep_core::analysis::sweep::{sweep_fits, FitRow};
use yieldsweep_core::spec::SceneKind;
use yieldsweep_figure::model::Figure;
use yieldsweep_figure::scenes::{self, FigurePoint};

use crate::http::error::ApiError;
use crate::science::friction::{self, Choice, Sources};
use crate::science::points::{done_points, rows};
use crate::AppState;

/// A sweep's scene, done points and fits; for a slip sweep also where its friction angles came
/// from.
pub(crate) struct Computed {
    pub scene: SceneKind,
    pub points: Vec<FigurePoint>,
    pub fits: Vec<FitRow>,
    pub friction: Option<Sources>,
}

/// A sweep's scene, its done points (with series when `for_figure` and the figure draws them),
/// its fits and, for a slip sweep, where its friction angles came from.
pub(crate) async fn compute(
    state: &AppState,
    sweep_id: i64,
    for_figure: bool,
    choice: &Choice,
) -> Result<Computed, ApiError> {
    let (scene, points) = done_points(state, sweep_id, for_figure).await?;
    let friction = if scene == SceneKind::SlipOrientation {
        Some(friction::sources(state, sweep_id, choice).await?)
    } else {
        None
    };
    let fits = sweep_fits(scene, &rows(&points), friction.as_ref().map(Sources::friction).unwrap_or_default());
    Ok(Computed { scene, points, fits, friction })
}

fn fit_json(f: &FitRow) -> Value {
    json!({ "fit": f.fit, "alpha": f.alpha, "name": f.name, "value": f.value, "error": f.error, "points": f.points })
}

/// What `/fits` answers (also the bundle's `fits.json`).
pub async fn fits_value(state: &AppState, sweep_id: i64, choice: &Choice) -> Result<Value, ApiError> {
    let c = compute(state, sweep_id, false, choice).await?;
    let mut body = json!({
        "sweep_id": sweep_id, "scene": c.scene.name(), "done_points": c.points.len(),
        "fits": c.fits.iter().map(fit_json).collect::<Vec<_>>(),
    });
    if let Some(f) = &c.friction {
        body["friction"] = f.json();
    }
    Ok(body)
}

/// The sweep's figure (`figure.svg` draws it; so does the bundle's).
pub async fn figure(state: &AppState, sweep_id: i64, choice: &Choice) -> Result<Figure, ApiError> {
    let c = compute(state, sweep_id, true, choice).await?;
    Ok(with_notes(scenes::figure(c.scene, &c.points, &c.fits), &c))
}

/// `figure` with the notes of what its theory lines took (a slip sweep's friction sources).
pub(crate) fn with_notes(mut figure: Figure, c: &Computed) -> Figure {
    if let Some(f) = &c.friction {
        figure.notes = vec![f.phi.caption(), f.phi0.caption()];
    }
    figure
}
