//! A goal sweep's progress as data (`GET /api/sweeps/{id}/goal`): its standing, each alpha
//! group's history of the goal's error against the core-hours spent, its rounds with where each
//! began, and that history as a figure panel (error on a log scale, the bound dashed), which the
//! dashboard draws as it draws the sweep's figure.

use serde::Serialize;
use yieldsweep_figure::model::{FigureLayer, FigurePanel};
use yieldsweep_figure::plot::{Axis, PALETTE};

use crate::store::rounds::{GoalState, HistoryRow, RoundRow};

/// An alpha group of the goal: its place in `history` and its legend's name.
#[derive(Debug, Clone, Serialize, PartialEq, utoipa::ToSchema)]
pub struct Group {
    pub group: i64,
    pub alpha: f64,
    /// `α = 0.5`.
    pub label: String,
}

/// A round, and the core-hours the done points had taken when it was planned (0 for the first;
/// `null` for one planned before the history began).
#[derive(Debug, Clone, Serialize, PartialEq, utoipa::ToSchema)]
pub struct Round {
    #[serde(flatten)]
    pub round: RoundRow,
    pub core_hours: Option<f64>,
}

/// What `GET /api/sweeps/{id}/goal` answers.
#[derive(Debug, Clone, Serialize, PartialEq, utoipa::ToSchema)]
pub struct GoalView {
    /// Where the goal stands now, as the sweep's summary says (`goal`).
    pub standing: GoalState,
    pub groups: Vec<Group>,
    /// Each group's standing each time it, the core-hours spent or the round changed, oldest
    /// first.
    pub history: Vec<HistoryRow>,
    pub rounds: Vec<Round>,
    /// The history drawn: per group, the stated error (solid) and the error it must reach
    /// (dashed) against the core-hours spent, each held until it next changed; `null` before
    /// the first fit. Its form is a panel of `figure.json`.
    #[schema(value_type = Option<Object>)]
    pub panel: Option<FigurePanel>,
}

/// The view of a goal `standing` with its groups' alphas and labels (in the order of
/// `history`'s groups), the goal's name (`herschel_bulkley.sigma_c`), its history and rounds.
pub fn goal_view(
    standing: GoalState,
    groups: &[(f64, String)],
    name: &str,
    history: Vec<HistoryRow>,
    rounds: Vec<RoundRow>,
) -> GoalView {
    let groups: Vec<Group> = groups
        .iter()
        .enumerate()
        .map(|(i, (alpha, label))| Group { group: i as i64, alpha: *alpha, label: label.clone() })
        .collect();
    let rounds = rounds
        .into_iter()
        .map(|round| {
            // The initial design is planned before anything is spent (its first rows are written
            // once it has landed).
            let core_hours = if round.number == 1 {
                Some(0.0)
            } else {
                history.iter().find(|h| h.round >= round.number).map(|h| h.core_hours)
            };
            Round { round, core_hours }
        })
        .collect();
    let panel = panel(&groups, name, &history);
    GoalView { standing, groups, history, rounds, panel }
}

/// `(x, y)` held from each point until the next, and the last until `until`.
fn steps(points: &[(f64, f64)], until: f64) -> Vec<[f64; 2]> {
    let mut out = Vec::with_capacity(2 * points.len());
    let mut push = |p: [f64; 2]| {
        if out.last() != Some(&p) {
            out.push(p);
        }
    };
    for (i, &(x, y)) in points.iter().enumerate() {
        push([x, y]);
        push([points.get(i + 1).map_or(until, |p| p.0).max(x), y]);
    }
    out
}

fn panel(groups: &[Group], name: &str, history: &[HistoryRow]) -> Option<FigurePanel> {
    let drawable = |v: Option<f64>| v.filter(|v| v.is_finite() && *v > 0.0);
    let now = history.iter().map(|h| h.core_hours).fold(0.0, f64::max);
    let mut layers = Vec::new();
    for g in groups {
        let rows: Vec<&HistoryRow> = history.iter().filter(|h| h.group == g.group).collect();
        let error: Vec<(f64, f64)> = rows.iter().filter_map(|h| Some((h.core_hours, drawable(h.error)?))).collect();
        let bound: Vec<(f64, f64)> = rows.iter().filter_map(|h| Some((h.core_hours, drawable(h.bound)?))).collect();
        if error.is_empty() {
            continue;
        }
        let color = PALETTE[g.group as usize % PALETTE.len()].to_string();
        layers.push(FigureLayer::Line {
            label: format!("{}: error", g.label),
            color: color.clone(),
            dashed: false,
            points: steps(&error, now),
        });
        layers.push(FigureLayer::Line {
            label: format!("{}: goal", g.label),
            color,
            dashed: true,
            points: steps(&bound, now),
        });
    }
    if layers.is_empty() {
        return None;
    }
    let parameter = name.rsplit('.').next().unwrap_or(name);
    Some(FigurePanel::new(
        "goal",
        &format!("The goal's error of {parameter} against core-hours"),
        Axis::linear("core-hours spent"),
        Axis::log(&format!("stated error of {parameter}")),
        layers,
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn row(group: i64, round: i64, core_hours: f64, error: Option<f64>) -> HistoryRow {
        let (value, bound) = (error.map(|_| 0.76), error.map(|_| 2e-3));
        HistoryRow { group, round, done_points: (core_hours * 1e5) as i64, core_hours, value, error, bound, at: 0 }
    }

    fn round(number: i64) -> RoundRow {
        RoundRow { number, planned: 5, predicted_core_hours: 1e-4, state: "landed".into(), reason: None, planned_at: 0 }
    }

    fn labels(alphas: &[f64]) -> Vec<(f64, String)> {
        alphas.iter().map(|a| (*a, format!("α = {a}"))).collect()
    }

    fn standing() -> GoalState {
        GoalState {
            goal: serde_json::json!({ "herschel_bulkley.sigma_c": "0.3%" }),
            met: false,
            value: None,
            error: None,
            bound: None,
            rounds: 2,
            core_hours: 0.0,
            budget_core_hours: 0.5,
            reason: None,
        }
    }

    /// Each group's error is held until it changes and up to the core-hours spent now, the
    /// bound beside it; a group without a fit draws nothing; a round begins where its first row is.
    #[test]
    fn the_history_is_drawn_as_steps_per_group_with_rounds_where_they_began() {
        let history = vec![
            row(0, 1, 0.0, None),
            row(1, 1, 0.0, None),
            row(0, 1, 1e-4, Some(8e-3)),
            row(0, 2, 1e-4, Some(8e-3)),
            row(0, 2, 3e-4, Some(1e-3)),
            row(1, 2, 4e-4, None),
        ];
        let view =
            goal_view(standing(), &labels(&[0.0, 0.5]), "herschel_bulkley.sigma_c", history, vec![round(1), round(2)]);
        assert_eq!(view.groups[1].label, "α = 0.5");
        assert_eq!(view.rounds.iter().map(|r| r.core_hours).collect::<Vec<_>>(), [Some(0.0), Some(1e-4)]);
        let panel = view.panel.expect("a group has a fit");
        assert!(panel.y.log && panel.title.contains("sigma_c"), "{panel:?}");
        let lines: Vec<(&str, bool, &Vec<[f64; 2]>)> = panel
            .layers
            .iter()
            .map(|l| match l {
                FigureLayer::Line { label, dashed, points, .. } => (label.as_str(), *dashed, points),
                FigureLayer::Points { .. } => panic!("points"),
            })
            .collect();
        assert_eq!(lines.len(), 2, "the group without a fit draws nothing: {lines:?}");
        assert_eq!(lines[0].0, "α = 0: error");
        assert_eq!(lines[0].2, &vec![[1e-4, 8e-3], [3e-4, 8e-3], [3e-4, 1e-3], [4e-4, 1e-3]]);
        assert_eq!((lines[1].0, lines[1].1), ("α = 0: goal", true));
        assert!(panel.y.extent.ticks.iter().all(|t| !t.label.is_empty() && t.value > 0.0), "{:?}", panel.y);
    }

    #[test]
    fn no_fit_yet_draws_no_panel() {
        let view =
            goal_view(standing(), &labels(&[0.0]), "herschel_bulkley.beta", vec![row(0, 1, 0.0, None)], vec![round(1)]);
        assert!(view.panel.is_none());
    }
}
