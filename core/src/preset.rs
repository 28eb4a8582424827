//! Presets: named trades of speed for accuracy a point or sweep may choose (`"preset": "draft"`).
//!
//! A preset fills the numerical knobs a point leaves unset: the time step, the integrator, the
//! lattice's precision, the length of the transients and of the averaging windows. Physics stays the user's: `L`, rates,
//! pressures and the windows that define a measurement (non-uniform yielding, annealing) are not
//! touched.
//! The expected errors are the systematic (time-discretisation) errors measured on the reference
//! points of `docs/ACCURACY.md` (`scripts/accuracy-report`); every result carries them.

/// A named speed/accuracy trade.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize), serde(rename_all = "snake_case"))]
pub enum Preset {
    /// Euler at dt = 0.02 (or 0.8 of the stability bound if lower), single-precision lattice
    /// rates, the base transients, half-length windows.
    Draft,
    /// Euler at dt = 0.01, transients x4, the base windows.
    #[default]
    Standard,
    /// Heun at dt = 0.005, transients x8, double-length windows.
    Fine,
}

/// The systematic error a preset is expected to add, from `docs/ACCURACY.md`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ExpectedError {
    /// Relative error of `<sigma>`.
    pub sigma_rel: f64,
    /// Relative error of `<e1>`.
    pub e1_rel: f64,
    /// Error of the slip deviation, in degrees.
    pub delta_deg: f64,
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
            Self::Standard => 0.01,
            Self::Fine => 0.005,
        }
    }

    /// The time step for a model whose explicit stability bound is `bound`: the preset's step,
    /// capped at 0.8 of the bound so that a preset never asks for an unstable step.
    pub fn dt_for(self, bound: f64) -> f64 {
        self.dt().min(0.8 * bound)
    }

    /// The lattice's precision: f32 for draft, whose time-step error is five orders above f32
    /// round-off (docs/ACCURACY.md §8); f64 otherwise.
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

    /// Factor on the default transients (and the annealed scene's preparation): the lattice
    /// hardens from its uniform start over a strain of about 5 (docs/ACCURACY.md §3).
    pub fn transient_factor(self) -> f64 {
        match self {
            Self::Draft => 1.0,
            Self::Standard => 4.0,
            Self::Fine => 8.0,
        }
    }

    /// Factor on the default averaging windows.
    pub fn window_factor(self) -> f64 {
        match self {
            Self::Draft => 0.5,
            Self::Standard => 1.0,
            Self::Fine => 2.0,
        }
    }

    /// Expected systematic error, measured on the flow and slip reference points against a
    /// converged reference (`docs/ACCURACY.md` §7: `scripts/accuracy-report`). It is dominated by
    /// the transient (the lattice hardens from its uniform start and `<e1>` drifts down for a strain
    /// of 10 or more), so it depends on the point; treat it as the scale of the bias, to be added
    /// to each scalar's statistical error. The slip deviation's bias is below the study's
    /// resolution (about 0.6 degrees per setting, `docs/ACCURACY.md` §6), so its figures bound what
    /// the runs showed: draft's was -0.20 +- 0.58 and -0.71 +- 0.56 degrees in two runs (solver
    /// 0.7.0 and 0.8.0).
    pub fn expected_error(self) -> ExpectedError {
        match self {
            Self::Draft => ExpectedError { sigma_rel: 5e-2, e1_rel: 1.1e-1, delta_deg: 1.0 },
            Self::Standard => ExpectedError { sigma_rel: 8e-3, e1_rel: 5e-2, delta_deg: 1.3 },
            Self::Fine => ExpectedError { sigma_rel: 1e-3, e1_rel: 6e-3, delta_deg: 0.4 },
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::integrator::Integrator;
    use crate::spec::{PointSpec, SceneKind};

    fn flow(preset: Option<Preset>) -> PointSpec {
        PointSpec { scene: Some(SceneKind::FlowCurve), preset, ..Default::default() }.normalized().expect("valid")
    }

    #[test]
    fn presets_fill_dt_integrator_and_windows() {
        let standard = flow(None);
        assert_eq!(standard.preset, Some(Preset::Standard));
        assert_eq!((standard.dt, standard.integrator), (Some(0.01), Some(Integrator::Euler)));
        let draft = flow(Some(Preset::Draft));
        let fine = flow(Some(Preset::Fine));
        assert_eq!((draft.dt, draft.integrator), (Some(0.02), Some(Integrator::Euler)));
        assert_eq!((fine.dt, fine.integrator), (Some(0.005), Some(Integrator::Heun)));
        let w = standard.window_strain.unwrap();
        assert_eq!(draft.window_strain, Some(0.5 * w));
        assert_eq!(fine.window_strain, Some(2.0 * w));
        let t = draft.transient_strain.unwrap();
        assert_eq!((standard.transient_strain, fine.transient_strain), (Some(4.0 * t), Some(8.0 * t)));
        let slip = |preset| {
            PointSpec { scene: Some(SceneKind::SlipOrientation), preset: Some(preset), ..Default::default() }
                .normalized()
                .unwrap()
                .windows
        };
        assert_eq!((slip(Preset::Draft), slip(Preset::Standard), slip(Preset::Fine)), (Some(5), Some(10), Some(20)));
    }

    #[test]
    fn explicit_fields_win_over_the_preset() {
        let s = PointSpec {
            scene: Some(SceneKind::FlowCurve),
            preset: Some(Preset::Fine),
            dt: Some(0.01),
            integrator: Some(Integrator::Euler),
            window_strain: Some(3.0),
            ..Default::default()
        }
        .normalized()
        .unwrap();
        assert_eq!((s.dt, s.integrator, s.window_strain), (Some(0.01), Some(Integrator::Euler), Some(3.0)));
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
        assert!(s.validate().is_ok());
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
                    assert!(s.validate().is_ok(), "{preset:?} B = {b} alpha = {alpha}: {:?}", s.validate().err());
                }
            }
        }
    }

    #[test]
    fn results_carry_the_preset_and_its_expected_error() {
        let spec = PointSpec {
            scene: Some(SceneKind::OneSiteFlowCurve),
            preset: Some(Preset::Draft),
            series_points: Some(0),
            ..Default::default()
        };
        let o = crate::run::run_point(&spec, &mut crate::observe::Silent).unwrap();
        assert_eq!(o.spec.preset, Some(Preset::Draft));
        let sigma = o.scalar("sigma").unwrap().value;
        let err = o.scalar("preset_error_sigma").unwrap().value;
        assert!((err - Preset::Draft.expected_error().sigma_rel * sigma.abs()).abs() < 1e-15);
        assert!(o.scalar("preset_error_e1").is_some());
    }
}
