//! The scenes of MODEL.md §3. Each computes only what it reports: one-site scenes never touch
//! an FFT, mean-only scenes keep no maps.
//!
//! | scene | module |
//! |---|---|
//! | `steady_state`, `one_site_flow_curve`, `flow_curve`, `failure_envelope`, `local_friction` with `"critical": "flow"`, `non_uniform_yielding` | [`steady`] |
//! | `local_friction` with `"critical": "quasi_static"` (its default) | [`local_yield`] |
//! | `slip_orientation` | [`slip`] |
//! | `annealed` | [`annealed`] |

pub mod annealed;
pub(crate) mod averaging;
pub mod local_yield;
pub mod slip;
pub mod steady;

use crate::lattice::Lattice;
use crate::one_site::OneSite;
use crate::real::Real;

/// A view of a lattice's fields: `(L, e1, e2, activity)`.
pub type FieldView<'a> = (usize, &'a [f64], &'a [f64], &'a [u32]);

/// Read access to a model's fields, for maps (`None` for the one-site model).
pub trait Fields {
    fn fields(&self) -> Option<FieldView<'_>>;
}

impl Fields for OneSite {
    fn fields(&self) -> Option<FieldView<'_>> {
        None
    }
}

impl<R: Real> Fields for Lattice<R> {
    fn fields(&self) -> Option<FieldView<'_>> {
        Some((self.size(), &self.e[0], &self.e[1], &self.activity))
    }
}

/// `a - b`, elementwise, scaled.
pub(crate) fn scaled_difference(a: &[f64], b: &[f64], scale: f64) -> Vec<f64> {
    a.iter().zip(b).map(|(x, y)| (x - y) * scale).collect()
}

/// Jump counts since a snapshot, as numbers.
pub(crate) fn activity_since(now: &[u32], then: &[u32]) -> Vec<f64> {
    now.iter().zip(then).map(|(a, b)| f64::from(a - b)).collect()
}
