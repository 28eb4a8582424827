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

use crate::observable::Observable;
use crate::spec::kinds::Control;
use crate::spec::target::TargetValue;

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
        [(Observable::measured(control).name(), measured), (Observable::E1.name(), volume)]
            .into_iter()
            .map(|(k, v)| (k.to_string(), TargetValue::Text(v.into())))
            .collect()
    }
}
