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
pub mod runner;
pub mod slip;
pub mod steady;

use crate::lattice::Lattice;
use crate::npy::Array;
use crate::one_site::OneSite;
use crate::real::Real;
use crate::scenes::runner::Dynamics;

/// A view of a lattice's fields: `(L, e1, e2, activity)`.
pub type FieldView<'a> = (usize, &'a [f64], &'a [f64], &'a [u32]);

/// Read access to a model's fields, for maps (`None` for the one-site model).
pub trait Fields {
    fn fields(&self) -> Option<FieldView<'_>>;
    /// The whole state a reader analyses after a run, as arrays (none for the one-site model):
    /// the strains `e1`, `e2`, `e3` (`L x L`, axis 0 is x), the basins' centres and half-widths
    /// of `e2` and `e3`, the plastic events per site since the start, and the time and strain.
    fn final_arrays(&self) -> Vec<Array> {
        Vec::new()
    }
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
    fn final_arrays(&self) -> Vec<Array> {
        let l = self.size();
        let map = |name: &str, values: &[f64]| Array { name: name.into(), shape: vec![l, l], values: values.to_vec() };
        let scalar = |name: &str, value: f64| Array { name: name.into(), shape: Vec::new(), values: vec![value] };
        vec![
            map("e1", &self.e[0]),
            map("e2", &self.e[1]),
            map("e3", &self.e[2]),
            map("e2_centre", &self.basins2.e0),
            map("e2_half_width", self.basins2.d()),
            map("e3_centre", &self.basins3.e0),
            map("e3_half_width", self.basins3.d()),
            map("plastic_events", &self.activity.iter().map(|&a| f64::from(a)).collect::<Vec<_>>()),
            scalar("time", self.time()),
            scalar("strain", self.strain()),
        ]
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
