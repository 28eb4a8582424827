//! Every scalar a point reports, each named once. The observables a steady state averages
//! ([`Observable`]: the name a result, a target and a CSV column use, a label for axes, a symbol
//! for column heads, its unit, and whether a target may name it), and beside them the scenes' own
//! scalars ([`SCENE_SCALARS`]: drifts, slip angles, the annealed sample's peak and overshoot...).
//! The averager, the targets, the figure and (through `/api/schema`) the dashboard read them from
//! here; the version guard's check points fail on a scalar this module does not list.

use crate::spec::kinds::Control;

/// A time-averaged observable of a steady state.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Observable {
    /// Macroscopic stress: measured under strain control, imposed under stress control.
    Stress,
    /// Rate of the mean shear strain: imposed under strain control, measured under stress control.
    Rate,
    E1,
    E3,
    Energy,
}

/// A scalar a point reports (an observable's mean or a scene's own number), by name.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ScalarInfo {
    /// Its name in a result, a target and a CSV column.
    pub name: &'static str,
    /// What an axis calls it.
    pub label: &'static str,
    /// What a column head calls it (`⟨σ⟩`).
    pub symbol: &'static str,
    /// Its unit, empty for a pure number.
    pub unit: &'static str,
}

const fn scalar(name: &'static str, label: &'static str, symbol: &'static str, unit: &'static str) -> ScalarInfo {
    ScalarInfo { name, label, symbol, unit }
}

/// The scalars the scenes report besides the observables' means (MODEL.md §3 says which scene
/// reports which).
pub const SCENE_SCALARS: [ScalarInfo; 35] = [
    scalar("sigma_drift", "drift of ⟨σ⟩ over the averaged part", "Δ⟨σ⟩", "stress"),
    scalar("gd_drift", "drift of ⟨γ̇⟩ over the averaged part", "Δ⟨γ̇⟩", "1/time"),
    scalar("e1_drift", "drift of ⟨e1⟩ over the averaged part", "Δ⟨e1⟩", "strain"),
    scalar("e3_drift", "drift of ⟨e3⟩ over the averaged part", "Δ⟨e3⟩", "strain"),
    scalar("energy_drift", "drift of ⟨V⟩ over the averaged part", "Δ⟨V⟩", "energy per site"),
    scalar("plastic_rate", "basin jumps per site and unit strain", "ν", "1/strain"),
    scalar("window_strain_done", "strain averaged over", "Δγ", "strain"),
    scalar("period", "stick-slip period", "T", "strain or time"),
    scalar("sigma_weakest_basin", "yield stress of the weakest basin", "σy,min", "stress"),
    scalar("sigma_strongest_basin", "yield stress of the strongest basin", "σy,max", "stress"),
    scalar("theta_plus", "slip angle θ₊", "θ₊", "degrees"),
    scalar("theta_minus", "slip angle θ₋", "θ₋", "degrees"),
    scalar("delta", "slip-line deviation from 45° δ", "δ", "degrees"),
    scalar("strain_cv_exponent", "decay exponent of the strain CV with the window", "β", ""),
    scalar("frozen_fraction", "fraction of sites that never jumped", "f₀", ""),
    scalar("strain_cv", "coefficient of variation of the accumulated e2", "CV", ""),
    scalar("strain_participation", "participation ratio of the accumulated e2", "PR", ""),
    scalar("strain_e1_correlation", "correlation of the accumulated e2 with e1", "r", ""),
    scalar("sigma_flow", "flow stress of the prepared steady state σ_flow", "σ_flow", "stress"),
    scalar("e1_flow", "volume of the prepared steady state", "e1_flow", "strain"),
    scalar("sigma_peak", "peak stress σ_peak", "σ_peak", "stress"),
    scalar("peak_fit_half_width", "half-width of the peak's fit", "w_peak", "strain"),
    scalar("strain_peak", "strain at the peak", "γ_peak", "strain"),
    scalar("sigma_plateau", "stress at the end of the loading", "σ_plateau", "stress"),
    scalar("overshoot", "stress overshoot σ_peak − σ_flow", "Δσ", "stress"),
    scalar("energy_before_anneal", "energy before annealing", "V_prep", "energy per site"),
    scalar("energy_annealed", "energy after annealing", "V_anneal", "energy per site"),
    scalar("energy_after_anneal", "energy after annealing and relaxing", "V_relax", "energy per site"),
    scalar("anneal_jumps_per_site", "basin moves per site while annealing", "n_anneal", "per site"),
    scalar("half_width_prepared", "mean basin half-width prepared", "D_prep", "strain"),
    scalar("half_width_loaded", "mean basin half-width after loading", "D_load", "strain"),
    scalar("band_width_final", "shear-band width at the end", "w_band", "sites"),
    scalar("band_exponent", "growth exponent of the band width", "ζ", ""),
    scalar("band_strip_width_final", "width of the strip across the band at the end", "w_strip", "sites"),
    scalar("band_strip_exponent", "growth exponent of the strip's width", "ζ_strip", ""),
];

/// Every scalar a point may report: the observables, then [`SCENE_SCALARS`].
pub fn scalars() -> impl Iterator<Item = ScalarInfo> {
    Observable::ALL.into_iter().map(Observable::info).chain(SCENE_SCALARS)
}

/// The scalar called `name`, if a point may report one.
pub fn scalar_named(name: &str) -> Option<ScalarInfo> {
    scalars().find(|s| s.name == name)
}

impl Observable {
    /// Every observable, in the order of the tracks and of their codes in a snapshot (a change
    /// of order is a change of the snapshot format).
    pub const ALL: [Observable; 5] = [Self::Stress, Self::Rate, Self::E1, Self::E3, Self::Energy];

    /// The observable as one of the scalars a point reports.
    pub fn info(self) -> ScalarInfo {
        match self {
            Self::Stress => scalar("sigma", "stress ⟨σ⟩", "⟨σ⟩", "stress"),
            Self::Rate => scalar("gd", "strain rate ⟨γ̇⟩", "⟨γ̇⟩", "1/time"),
            Self::E1 => scalar("e1", "volume ⟨e1⟩", "⟨e1⟩", "strain"),
            Self::E3 => scalar("e3", "shear ⟨e3⟩", "⟨e3⟩", "strain"),
            Self::Energy => scalar("energy", "energy ⟨V⟩", "⟨V⟩", "energy per site"),
        }
    }

    /// Whether a point's `target` may name it where it is measured (not imposed): all but `e3`.
    pub fn takes_target(self) -> bool {
        self != Self::E3
    }

    pub fn name(self) -> &'static str {
        self.info().name
    }

    /// The observable called `name`, if there is one.
    pub fn named(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|o| o.name() == name)
    }

    /// The observable a run under `control` measures (the other of stress and rate is imposed).
    pub fn measured(control: Control) -> Self {
        match control {
            Control::Strain => Self::Stress,
            Control::Stress => Self::Rate,
        }
    }

    /// Whether a target may name it under `control`: not the imposed one of stress and rate.
    pub fn takes_target_under(self, control: Control) -> bool {
        let imposed = match control {
            Control::Strain => Self::Rate,
            Control::Stress => Self::Stress,
        };
        self.takes_target() && self != imposed
    }

    /// Its index among [`Observable::ALL`] (the declaration order, which `ALL` follows).
    pub(crate) fn index(self) -> usize {
        self as usize
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_are_distinct_and_found_again() {
        for o in Observable::ALL {
            assert_eq!(Observable::named(o.name()), Some(o));
            assert_eq!(Observable::ALL[o.index()], o);
        }
        assert_eq!(Observable::named("plastic_rate"), None);
    }

    /// One name, one scalar; and every observable's drift (which an average may report) is listed.
    #[test]
    fn scalar_names_are_distinct_and_cover_the_drifts() {
        let names: Vec<&str> = scalars().map(|s| s.name).collect();
        assert!(names.iter().enumerate().all(|(i, n)| !names[..i].contains(n)), "a scalar is listed twice");
        for o in Observable::ALL {
            assert!(scalar_named(&format!("{}_drift", o.name())).is_some(), "{}_drift", o.name());
        }
        assert_eq!(scalar_named("sigma").map(|s| s.symbol), Some("⟨σ⟩"));
    }

    #[test]
    fn a_target_names_a_measured_observable_only() {
        let under = |c| Observable::ALL.into_iter().filter(move |o| o.takes_target_under(c)).map(Observable::name);
        assert_eq!(under(Control::Strain).collect::<Vec<_>>(), ["sigma", "e1", "energy"]);
        assert_eq!(under(Control::Stress).collect::<Vec<_>>(), ["gd", "e1", "energy"]);
    }
}
