//! Presets: named trades of speed for accuracy a point or sweep may choose (`"preset": "draft"`).
//!
//! A preset fills the numerical knobs a point leaves unset: the time step, the integrator, the
//! lattice's precision, and how a lattice run reaches and measures its steady state: the
//! replicas, the target errors, the least steady strain judged and the budget (`max_strain`).
//! Physics stays the user's: `L`, rates, pressures and the windows that define a measurement
//! (non-uniform yielding, annealing) are not touched. A result states its own measured errors,
//! whether it converged and whether its targets were met; `docs/ACCURACY.md` measures what
//! each preset gives over a grid of points.

use std::collections::BTreeMap;

use crate::spec::{Control, TargetValue};

/// A named speed/accuracy trade.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize), serde(rename_all = "snake_case"))]
pub enum Preset {
    /// Euler at dt = 0.02 (or 0.8 of the stability bound if lower), single-precision lattice
    /// rates, two replicas, a small budget: fast, and honest about how far it got.
    Draft,
    /// Euler at dt = 0.01, four replicas, targets of 0.25 % in sigma and 1 % in e1.
    #[default]
    Standard,
    /// Heun at dt = 0.01, eight replicas, targets of 0.1 % in sigma and 0.5 % in e1.
    Fine,
}

impl Preset {
    pub const ALL: [Preset; 3] = [Preset::Draft, Preset::Standard, Preset::Fine];

    pub fn name(self) -> &'static str {
        match self {
            Self::Draft => "draft",
            Self::Standard => "standard",
            Self::Fine => "fine",
        }
    }

    /// The time step the preset asks for (before the stability cap of [`Preset::dt_for`]).
    pub fn dt(self) -> f64 {
        match self {
            Self::Draft => 0.02,
            Self::Standard | Self::Fine => 0.01,
        }
    }

    /// The time step for a model whose explicit stability bound is `bound`: the preset's step,
    /// capped at 0.8 of the bound so that a preset never asks for an unstable step.
    pub fn dt_for(self, bound: f64) -> f64 {
        self.dt().min(0.8 * bound)
    }

    /// The lattice's precision: f32 for draft, whose time-step error is five orders above f32
    /// round-off (docs/ACCURACY.md); f64 otherwise.
    pub fn precision(self) -> crate::real::Precision {
        match self {
            Self::Draft => crate::real::Precision::F32,
            _ => crate::real::Precision::F64,
        }
    }

    pub fn integrator(self) -> crate::integrator::Integrator {
        match self {
            Self::Fine => crate::integrator::Integrator::Heun,
            _ => crate::integrator::Integrator::Euler,
        }
    }

    /// Factor on the one-site model's fixed transient.
    pub fn transient_factor(self) -> f64 {
        match self {
            Self::Draft => 1.0,
            Self::Standard => 4.0,
            Self::Fine => 8.0,
        }
    }

    /// Factor on the fixed windows: one-site averages, the number of slip windows, the maps'
    /// window of a steady state.
    pub fn window_factor(self) -> f64 {
        match self {
            Self::Draft => 0.5,
            Self::Standard => 1.0,
            Self::Fine => 2.0,
        }
    }

    /// Independent replicas of a lattice average: their spread is what makes its error honest
    /// (the lattice's slow modes hide from one run's autocorrelation; `stats::replicas`).
    pub fn replicas(self) -> u32 {
        match self {
            Self::Draft => 2,
            Self::Standard => 4,
            Self::Fine => 8,
        }
    }

    /// The strain of a lattice replica's first run (`min_strain`). Long enough that the steady
    /// state at L = 64 is usually reached within its first half: the lattice relaxes from its
    /// uniform start over strains of 10 (alpha = 0) to 75 (alpha = 0.4), and at alpha >= 0.3 a
    /// replica may sit in a metastable state, flat to any detector, for strains of 50-150
    /// (docs/ACCURACY.md).
    pub fn min_strain(self) -> f64 {
        match self {
            Self::Draft => 20.0,
            Self::Standard | Self::Fine => 100.0,
        }
    }

    /// The most strain a lattice replica runs (`max_strain`): the first run doubled twice
    /// (draft: once).
    pub fn max_strain(self) -> f64 {
        match self {
            Self::Draft => 2.0 * self.min_strain(),
            _ => 4.0 * self.min_strain(),
        }
    }

    /// Under stress control: the time of a replica's first run.
    pub fn min_time(self) -> f64 {
        100.0 * self.min_strain()
    }

    /// Under stress control: the most time a replica runs (`max_time`).
    pub fn max_time(self) -> f64 {
        100.0 * self.max_strain()
    }

    /// The errors a lattice average runs to (relative): its measured observable (`sigma`, or
    /// `gd` under stress control) and the volume.
    pub fn targets(self, control: Control) -> BTreeMap<String, TargetValue> {
        let (measured, volume) = match self {
            Self::Draft => ("1%", "5%"),
            Self::Standard => ("0.25%", "1%"),
            Self::Fine => ("0.1%", "0.5%"),
        };
        let name = match control {
            Control::Strain => "sigma",
            Control::Stress => "gd",
        };
        [(name, measured), ("e1", volume)]
            .into_iter()
            .map(|(k, v)| (k.to_string(), TargetValue::Text(v.into())))
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::integrator::Integrator;
    use crate::spec::{NormalizedSpec, PointSpec, SceneKind};

    fn flow(preset: Option<Preset>) -> NormalizedSpec {
        PointSpec { scene: Some(SceneKind::FlowCurve), preset, ..Default::default() }.normalized().expect("valid")
    }

    #[test]
    fn presets_fill_dt_integrator_budgets_and_targets() {
        let standard = flow(None);
        assert_eq!(standard.preset, Some(Preset::Standard));
        assert_eq!((standard.dt, standard.integrator), (Some(0.01), Some(Integrator::Euler)));
        let draft = flow(Some(Preset::Draft));
        let fine = flow(Some(Preset::Fine));
        assert_eq!((draft.dt, draft.integrator), (Some(0.02), Some(Integrator::Euler)));
        assert_eq!((fine.dt, fine.integrator), (Some(0.01), Some(Integrator::Heun)));
        // An average detects its transient and runs to its targets: no fixed spans.
        for s in [&draft, &standard, &fine] {
            assert_eq!((s.transient_strain, s.window_strain), (None, None));
        }
        assert_eq!((draft.replicas, standard.replicas, fine.replicas), (Some(2), Some(4), Some(8)));
        assert_eq!((draft.min_strain, standard.min_strain), (Some(20.0), Some(100.0)));
        assert_eq!((draft.max_strain, standard.max_strain), (Some(40.0), Some(400.0)));
        let target = standard.target.clone().unwrap();
        assert_eq!(target["sigma"], TargetValue::Text("0.25%".into()));
        assert_eq!(target["e1"], TargetValue::Text("1%".into()));
        let slip = |preset| {
            PointSpec { scene: Some(SceneKind::SlipOrientation), preset: Some(preset), ..Default::default() }
                .normalized()
                .unwrap()
        };
        let windows = |p| slip(p).windows;
        assert_eq!(
            (windows(Preset::Draft), windows(Preset::Standard), windows(Preset::Fine)),
            (Some(5), Some(10), Some(20))
        );
        // Slip windows are measurements: fixed; the targets still judge the steady state.
        assert_eq!(slip(Preset::Standard).window_strain, Some(0.2));
        assert_eq!(slip(Preset::Standard).target, Some(Preset::Standard.targets(Control::Strain)));
    }

    #[test]
    fn explicit_fields_win_over_the_preset() {
        let s = PointSpec {
            scene: Some(SceneKind::FlowCurve),
            preset: Some(Preset::Fine),
            dt: Some(0.01),
            integrator: Some(Integrator::Euler),
            replicas: Some(3),
            target: Some([("sigma".to_string(), TargetValue::Absolute(0.01))].into()),
            ..Default::default()
        }
        .normalized()
        .unwrap();
        assert_eq!((s.dt, s.integrator, s.replicas), (Some(0.01), Some(Integrator::Euler), Some(3)));
        assert_eq!(s.target, Some([("sigma".to_string(), TargetValue::Absolute(0.01))].into()));
        // A user's targets replace the preset's whole.
        assert!(!s.target.as_ref().unwrap().contains_key("e1"));
    }

    #[test]
    fn a_preset_never_asks_for_an_unstable_step() {
        // B = 100 lowers the lattice bound to 0.02: draft's 0.02 is capped at 0.8 of it.
        let s = PointSpec {
            scene: Some(SceneKind::FlowCurve),
            preset: Some(Preset::Draft),
            b: Some(100.0),
            ..Default::default()
        };
        let n = s.normalized().unwrap();
        let bound = crate::params::lattice_dt_bound(100.0, 0.0);
        assert!((n.dt.unwrap() - 0.8 * bound).abs() < 1e-15, "dt {:?}, bound {bound}", n.dt);
        assert!(s.normalized().and_then(|n| n.validate()).is_ok());
        for preset in Preset::ALL {
            for b in [0.05, 4.0, 50.0, 100.0] {
                for alpha in [-1.0, 0.0, 1.0] {
                    let s = PointSpec {
                        scene: Some(SceneKind::FlowCurve),
                        preset: Some(preset),
                        b: Some(b),
                        alpha: Some(alpha),
                        ..Default::default()
                    };
                    assert!(
                        s.normalized().and_then(|n| n.validate()).is_ok(),
                        "{preset:?} B = {b} alpha = {alpha}: {:?}",
                        s.normalized().and_then(|n| n.validate()).err()
                    );
                }
            }
        }
    }
}
