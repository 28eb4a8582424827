//! Time integrators, selectable per point.
//!
//! Both are explicit, with the same real-axis stability interval `dt lambda <= 2`, so they share
//! the bound of [`crate::params`]. Heun is second order between basin jumps; its predictor stage
//! uses the periodic continuation of the current basin ([`crate::basins::force`]), which agrees
//! with the next basin's force at the shared edge, and jumps are committed once per step.

/// The integration scheme.
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize), serde(rename_all = "snake_case"))]
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub enum Integrator {
    /// Explicit Euler: one force evaluation per step.
    #[default]
    Euler,
    /// Heun (explicit trapezoid): two force evaluations per step, second order.
    Heun,
}

impl Integrator {
    pub const ALL: [Integrator; 2] = [Self::Euler, Self::Heun];

    pub fn name(self) -> &'static str {
        match self {
            Self::Euler => "euler",
            Self::Heun => "heun",
        }
    }

    /// Force evaluations per step, for cost estimates.
    pub fn stages(self) -> u64 {
        match self {
            Self::Euler => 1,
            Self::Heun => 2,
        }
    }
}
