//! What each goal a sweep may name is about: the planner that serves it, the axis whose range
//! it chooses values from, and the observable it fits. [`super::GOALS`] says which scene
//! serves which goal; this says what the goal is.

use super::Parameter;

/// The planner a goal takes.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Planner {
    /// A Herschel-Bulkley parameter of a flow curve (`super::plan_group`).
    HerschelBulkley(Parameter),
    /// The slope of a straight line (`super::slope`).
    Slope,
    /// Where the observable crosses `level` along the axis (`super::bisection`).
    Crossing { level: f64 },
    /// The observable's mean over seeds at each of the axis's listed values (`super::mean`).
    Mean,
}

/// A goal's planner, axis and observable.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Kind {
    pub planner: Planner,
    /// The point field whose range the planner chooses values from (`gd`, `p`, `alpha`); for a
    /// mean, the field whose listed values it gives seeds.
    pub axis: &'static str,
    /// The scalar a point reports that the fit takes.
    pub observable: &'static str,
}

impl Kind {
    /// The goal named `name` (`envelope.sin_phi`).
    pub fn of(name: &str) -> Option<Kind> {
        let kind = |planner, axis, observable| Some(Kind { planner, axis, observable });
        match name {
            "envelope.sin_phi" | "local_friction.sin_phi" => kind(Planner::Slope, "p", "sigma"),
            "slip.slope" => kind(Planner::Slope, "alpha", "delta"),
            // Fig. 7: the spread dies out with the window above nu = 1/4 and persists below.
            "non_uniform.alpha_c" => kind(Planner::Crossing { level: 0.25 }, "alpha", "strain_cv_exponent"),
            // Fig. 8-10: the stress overshoot of annealed samples, a mean over seeds per alpha.
            "annealed.overshoot" => kind(Planner::Mean, "alpha", "overshoot"),
            _ => kind(Planner::HerschelBulkley(Parameter::of(name)?), "gd", "sigma"),
        }
    }

    /// Whether each value of alpha is a group with its own fit and goal (not when alpha is
    /// the axis the planner chooses along).
    pub fn groups_by_alpha(&self) -> bool {
        self.axis != "alpha"
    }

    /// Whether the goal's axis is a range the planner chooses values from (else a list of
    /// values, each given seeds: a mean).
    pub fn takes_range(&self) -> bool {
        self.planner != Planner::Mean
    }
}

/// The axes some goal ranges over, once each (`gd`, `p`, `alpha`): where a spec may give a range.
pub fn goal_axes() -> Vec<&'static str> {
    let mut axes: Vec<&str> =
        super::goal_names().into_iter().filter_map(|g| Kind::of(g).filter(Kind::takes_range).map(|k| k.axis)).collect();
    axes.sort_unstable();
    axes.dedup();
    axes
}
