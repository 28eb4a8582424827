//! The shear potentials `U2` of the one-site model (MODEL.md §1), all with minimum value 0.

use std::f64::consts::PI;

use crate::basins;

/// Which `U2` the one-site model uses.
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize), serde(rename_all = "snake_case"))]
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum PotentialKind {
    /// `1 - cos x`, period `2 pi`.
    Smooth,
    /// `(x - round x)^2 / 2`, parabolas joined at cusps, period 1.
    Cuspy,
    /// The random cosine basins of the lattice model, at one site.
    Stochastic,
}

/// Bounds on `U2`, `|U2'|`, `|U2''|`, for the stability bound on `dt`.
#[derive(Debug, Clone, Copy)]
pub struct Bounds {
    pub u_max: f64,
    pub du_max: f64,
    pub ddu_max: f64,
}

impl PotentialKind {
    pub const ALL: [PotentialKind; 3] = [Self::Smooth, Self::Cuspy, Self::Stochastic];

    pub fn name(self) -> &'static str {
        match self {
            Self::Smooth => "smooth",
            Self::Cuspy => "cuspy",
            Self::Stochastic => "stochastic",
        }
    }

    pub fn bounds(self) -> Bounds {
        match self {
            Self::Smooth => Bounds { u_max: 2.0, du_max: 1.0, ddu_max: 1.0 },
            Self::Cuspy => Bounds { u_max: 0.125, du_max: 0.5, ddu_max: 1.0 },
            Self::Stochastic => {
                let w = PI / basins::D_MIN;
                Bounds { u_max: 2.0, du_max: w, ddu_max: w * w }
            }
        }
    }

    /// Whether a model with this potential draws no random numbers (smooth, cuspy): its seeds all
    /// give the same bits, and its steady state under a constant drive is a periodic cycle.
    pub fn deterministic(self) -> bool {
        self != Self::Stochastic
    }

    /// The natural strain scale: one period, or a mean basin width for the stochastic potential.
    pub fn period(self) -> f64 {
        match self {
            Self::Smooth => 2.0 * PI,
            Self::Cuspy => 1.0,
            Self::Stochastic => basins::D_MIN + basins::D_MAX,
        }
    }
}
