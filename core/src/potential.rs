//! The shear potentials `U2` of the one-site model (MODEL.md §1), all with minimum value 0.

use std::f64::consts::PI;

use crate::basins;
use crate::rng::SolverRng;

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

    /// The natural strain scale: one period, or a mean basin width for the stochastic potential.
    pub fn period(self) -> f64 {
        match self {
            Self::Smooth => 2.0 * PI,
            Self::Cuspy => 1.0,
            Self::Stochastic => basins::D_MIN + basins::D_MAX,
        }
    }
}

/// A potential with its state (the current basin, for the stochastic one).
#[derive(Debug, Clone)]
pub enum Potential {
    Smooth,
    Cuspy,
    Stochastic { e0: f64, d: f64 },
}

impl Potential {
    pub fn new(kind: PotentialKind, rng: &mut SolverRng) -> Self {
        match kind {
            PotentialKind::Smooth => Self::Smooth,
            PotentialKind::Cuspy => Self::Cuspy,
            PotentialKind::Stochastic => Self::Stochastic { e0: 0.0, d: basins::draw_half_width(rng) },
        }
    }

    /// `(U2(x), -U2'(x))`.
    #[inline]
    pub fn energy_and_force(&self, x: f64) -> (f64, f64) {
        match *self {
            Self::Smooth => {
                let (s, c) = x.sin_cos();
                (1.0 - c, -s)
            }
            Self::Cuspy => {
                let y = x - x.round();
                (0.5 * y * y, -y)
            }
            Self::Stochastic { e0, d } => basins::energy_and_force(x - e0, d),
        }
    }

    /// Commits the state for strain `x` (moves the stochastic basin); returns jumps made.
    #[inline]
    pub fn settle(&mut self, x: f64, rng: &mut SolverRng) -> u32 {
        match self {
            Self::Stochastic { e0, d } => basins::relocate(x, e0, d, rng),
            _ => 0,
        }
    }
}
