//! Where a slip-orientation sweep's Mohr-Coulomb and Karimi-Barrat lines take their friction
//! angles from: `phi(alpha)` from a failure-envelope sweep, `phi0(alpha)` from a local-friction
//! sweep, each **of the same material** as the slip sweep, or the paper's `phi = phi0 = 1.1
//! alpha`, as the user chooses (`?friction=matched|paper`, or a sweep of their own with
//! `?phi_sweep=ID`, `?phi0_sweep=ID`). What was used, and why, is stated beside the fits.
//!
//! The material is `B` (the bulk modulus; alpha is the variable of the fit): a candidate sweep's
//! done points must all share the slip sweep's `B`. Among those with the fit (`d phi / d alpha`,
//! which needs two alphas or more), the one at the slip sweep's `L` is preferred (one-site
//! local friction has none), then the one whose fit spans the most alphas (a small test sweep
//! does not outrank a full one), then the newest.

use std::collections::HashMap;

use serde::Serialize;
use serde_json::Value;
use yieldsweep_core::analysis::sweep::{sweep_fits, Friction, PAPER_PHI_PER_ALPHA};
use yieldsweep_core::spec::{PointSpec, SceneKind};

use crate::expand::SpecError;
use crate::http::error::ApiError;
use crate::science::points::{done_points, rows};
use crate::store::sweeps::summary;
use crate::AppState;

/// What the user asked the theories to use.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Choice {
    /// `paper`: the paper's values for both angles (unless pinned).
    paper: bool,
    phi_sweep: Option<i64>,
    phi0_sweep: Option<i64>,
}

impl Choice {
    /// The choice in a query of the fits and figure routes (which take no other parameter:
    /// `query::guard` refuses them before).
    pub fn from_query(query: &HashMap<String, String>) -> Result<Self, ApiError> {
        let paper = match query.get("friction").map(String::as_str) {
            None | Some("matched") => false,
            Some("paper") => true,
            Some(v) => {
                return Err(SpecError::query(
                    "friction",
                    format!("must be matched or paper, got {v:?}"),
                    "matched, paper",
                )
                .into())
            }
        };
        let id = |name: &str| -> Result<Option<i64>, ApiError> {
            query
                .get(name)
                .map(|v| {
                    v.parse::<i64>().ok().filter(|id| *id > 0).ok_or_else(|| {
                        SpecError::query(name, format!("must be a sweep id, got {v:?}"), "a positive integer").into()
                    })
                })
                .transpose()
        };
        Ok(Self { paper, phi_sweep: id("phi_sweep")?, phi0_sweep: id("phi0_sweep")? })
    }
}

/// One angle's source, as `fits.json` states it.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Source {
    /// `phi` or `phi0`.
    pub angle: &'static str,
    /// Radians per unit alpha.
    pub per_alpha: f64,
    pub error: Option<f64>,
    /// `sweep` or `paper`.
    pub source: &'static str,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub sweep: Option<SourceSweep>,
    /// Why this source: matched on what, or why the paper's value stands in.
    pub reason: String,
}

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SourceSweep {
    pub id: i64,
    pub name: String,
    pub scene: &'static str,
    /// The sweep's `B` (several when its points differ).
    #[serde(rename = "B")]
    pub b: Vec<f64>,
    #[serde(rename = "L")]
    pub l: Vec<i64>,
    /// Alphas in its `d angle / d alpha` fit.
    pub alphas: usize,
}

impl Source {
    /// The line of the figure's caption: `φ = 1.05 α from #3 "Fig 6" (B = 4, L = 32)`.
    pub fn caption(&self) -> String {
        let symbol = if self.angle == "phi" { "φ" } else { "φ0" };
        match &self.sweep {
            Some(s) => format!(
                "{symbol} = {:.3} α from #{} “{}” ({}{})",
                self.per_alpha,
                s.id,
                short(&s.name),
                list("B", &s.b),
                if s.l.is_empty() { String::new() } else { format!(", {}", list("L", &s.l)) }
            ),
            None => format!("{symbol} = {PAPER_PHI_PER_ALPHA} α (paper): {}", self.reason),
        }
    }
}

/// A sweep's name cut to fit a caption line.
fn short(name: &str) -> String {
    const MAX: usize = 24;
    if name.chars().count() <= MAX {
        name.into()
    } else {
        format!("{}…", name.chars().take(MAX - 1).collect::<String>())
    }
}

fn list<T: std::fmt::Display>(name: &str, values: &[T]) -> String {
    let values: Vec<String> = values.iter().map(ToString::to_string).collect();
    format!("{name} = {}", values.join(", "))
}

/// Both angles' sources, and the numbers the core's fits take.
#[derive(Debug, Clone, PartialEq)]
pub struct Sources {
    pub phi: Source,
    pub phi0: Source,
}

impl Sources {
    pub fn friction(&self) -> Friction {
        Friction { phi_per_alpha: Some(self.phi.per_alpha), phi0_per_alpha: Some(self.phi0.per_alpha) }
    }

    pub fn json(&self) -> Value {
        serde_json::json!({ "phi": self.phi, "phi0": self.phi0 })
    }

    pub fn caption(&self) -> String {
        format!("{}; {}", self.phi.caption(), self.phi0.caption())
    }
}

/// The materials (`B`) and sizes (`L`) of a sweep's points, each sorted and distinct.
#[derive(Debug, Clone, PartialEq)]
struct Material {
    b: Vec<f64>,
    l: Vec<i64>,
}

fn material<'a>(specs: impl Iterator<Item = &'a PointSpec>) -> Material {
    let (mut b, mut l) = (Vec::<f64>::new(), Vec::<i64>::new());
    for spec in specs {
        if let Some(v) = spec.b {
            if !b.iter().any(|x| same(*x, v)) {
                b.push(v);
            }
        }
        if let Some(v) = spec.l {
            if !l.contains(&v) {
                l.push(v);
            }
        }
    }
    b.sort_by(f64::total_cmp);
    l.sort_unstable();
    Material { b, l }
}

impl Material {
    /// All its points are of this `B`.
    fn is_only(&self, b: f64) -> bool {
        matches!(self.b[..], [x] if same(x, b))
    }
}

/// One rule for "the same B": equal to 1e-9, as alphas are grouped.
fn same(a: f64, b: f64) -> bool {
    (a - b).abs() <= 1e-9 * a.abs().max(b.abs()).max(1.0)
}

/// What a candidate sweep offers for one angle.
struct Candidate {
    sweep: SourceSweep,
    per_alpha: f64,
    error: Option<f64>,
}

/// The scene and fit that give `angle`.
fn fit_of(angle: &str) -> (SceneKind, &'static str) {
    if angle == "phi" {
        (SceneKind::FailureEnvelope, "dphi_dalpha")
    } else {
        (SceneKind::LocalFriction, "dphi0_dalpha")
    }
}

/// Sweep `id`'s fit of `angle`, if it has one yet (and, with `of_b`, if its points are all of
/// that `B`: other materials are passed over before their fits are computed).
async fn candidate(state: &AppState, id: i64, angle: &str, of_b: Option<f64>) -> Result<Option<Candidate>, ApiError> {
    let (scene, name) = fit_of(angle);
    let (sweep_scene, points) = done_points(state, id, false).await?;
    if sweep_scene != scene {
        return Ok(None);
    }
    let m = material(points.iter().map(|p| &p.spec));
    if of_b.is_some_and(|b| !m.is_only(b)) {
        return Ok(None);
    }
    let fits = sweep_fits(scene, &rows(&points), Friction::default());
    let Some(fit) = fits.iter().find(|f| f.name == name && f.value.is_finite()) else { return Ok(None) };
    let found = summary(&state.db.read, id).await?;
    Ok(Some(Candidate {
        sweep: SourceSweep { id, name: found.name, scene: scene.name(), b: m.b, l: m.l, alphas: fit.points },
        per_alpha: fit.value,
        error: fit.error,
    }))
}

/// The sources for slip sweep `sweep_id` under `choice`.
pub async fn sources(state: &AppState, sweep_id: i64, choice: &Choice) -> Result<Sources, ApiError> {
    let specs: Vec<(String,)> = sqlx::query_as(
        "SELECT p.spec_json FROM sweep_points sp JOIN points p ON p.id = sp.point_id WHERE sp.sweep_id = ?",
    )
    .bind(sweep_id)
    .fetch_all(&state.db.read)
    .await?;
    let specs: Vec<PointSpec> =
        specs.iter().map(|(s,)| crate::store::points::stored_spec(s)).collect::<anyhow::Result<_>>()?;
    let own = material(specs.iter());
    Ok(Sources {
        phi: source(state, "phi", choice.phi_sweep, choice.paper, &own).await?,
        phi0: source(state, "phi0", choice.phi0_sweep, choice.paper, &own).await?,
    })
}

async fn source(
    state: &AppState,
    angle: &'static str,
    pinned: Option<i64>,
    paper: bool,
    own: &Material,
) -> Result<Source, ApiError> {
    let (scene, fit) = fit_of(angle);
    let paper_source = |reason: String| Source {
        angle,
        per_alpha: PAPER_PHI_PER_ALPHA,
        error: None,
        source: "paper",
        sweep: None,
        reason,
    };
    let from_sweep = |c: Candidate, reason: String| Source {
        angle,
        per_alpha: c.per_alpha,
        error: c.error,
        source: "sweep",
        sweep: Some(c.sweep),
        reason,
    };
    let field = if angle == "phi" { "phi_sweep" } else { "phi0_sweep" };
    if let Some(id) = pinned {
        let c = candidate(state, id, angle, None).await.map_err(|e| match e {
            ApiError::NotFound { .. } => SpecError::query(field, format!("no sweep {id}"), "an existing sweep").into(),
            e => e,
        })?;
        let Some(c) = c else {
            return Err(SpecError::query(
                field,
                format!(
                    "sweep {id} has no {fit} fit: it is not a {} sweep, or has done points at fewer than two alphas",
                    scene.name()
                ),
                &format!("a {} sweep with a {fit} fit", scene.name()),
            )
            .into());
        };
        let reason = if matches!(c.sweep.b[..], [x] if own.is_only(x)) {
            format!("asked for ({field}={id}), same B")
        } else {
            format!(
                "asked for ({field}={id}); its {} against this sweep's {}",
                list("B", &c.sweep.b),
                list("B", &own.b)
            )
        };
        return Ok(from_sweep(c, reason));
    }
    if paper {
        return Ok(paper_source("asked for (friction=paper)".into()));
    }
    let [b] = own.b[..] else {
        return Ok(paper_source(format!("this sweep's points have {}: no one material to match", list("B", &own.b))));
    };
    let ids: Vec<(i64,)> =
        sqlx::query_as("SELECT id FROM sweeps WHERE json_extract(spec_json, '$.scene') = ? ORDER BY id DESC")
            .bind(scene.name())
            .fetch_all(&state.db.read)
            .await?;
    let mut best: Option<((bool, usize), Candidate)> = None;
    for (id,) in ids {
        let Some(c) = candidate(state, id, angle, Some(b)).await? else { continue };
        let rank = (!own.l.is_empty() && c.sweep.l == own.l, c.sweep.alphas);
        // Ids come newest first: a later one replaces the best only when it ranks higher.
        if best.as_ref().is_none_or(|(r, _)| rank > *r) {
            best = Some((rank, c));
        }
    }
    Ok(match best {
        Some(((same_l, _), c)) => {
            let reason = if same_l {
                format!("matched: B = {b}, same L")
            } else {
                format!("matched: B = {b} (the most alphas among {} sweeps at this B)", scene.name())
            };
            from_sweep(c, reason)
        }
        None => paper_source(format!("no {} sweep at B = {b} has a {fit} fit yet", scene.name())),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn q(pairs: &[(&str, &str)]) -> HashMap<String, String> {
        pairs.iter().map(|(k, v)| (k.to_string(), v.to_string())).collect()
    }

    #[test]
    fn the_query_names_a_bad_parameter_and_what_is_allowed() {
        assert_eq!(Choice::from_query(&q(&[])).unwrap(), Choice::default());
        let c = Choice::from_query(&q(&[("friction", "paper"), ("phi_sweep", "3")])).unwrap();
        assert!(c.paper && c.phi_sweep == Some(3) && c.phi0_sweep.is_none());
        for (pairs, field) in [
            (&[("friction", "newest")][..], "friction"),
            (&[("phi_sweep", "x")][..], "phi_sweep"),
            (&[("phi0_sweep", "0")][..], "phi0_sweep"),
        ] {
            let ApiError::Invalid(e) = Choice::from_query(&q(pairs)).unwrap_err() else { panic!() };
            assert_eq!(e.field, field);
            assert!(e.allowed.is_some());
        }
    }

    #[test]
    fn a_material_lists_each_b_and_l_once() {
        let spec = |b: f64, l: Option<i64>| PointSpec { b: Some(b), l, ..PointSpec::default() };
        let specs = [spec(4.0, Some(32)), spec(4.0 + 1e-12, Some(64)), spec(2.0, Some(32)), spec(4.0, None)];
        assert_eq!(material(specs.iter()), Material { b: vec![2.0, 4.0], l: vec![32, 64] });
    }
}
