//! Extensions: which new spec extends a done point (tighter targets, a larger budget), so that a
//! run from the point's final snapshot gives the bits of the new spec run from its start.

use std::collections::BTreeMap;

use crate::params::ParamError;
use crate::spec::fields::PointSpec;
use crate::spec::kinds::ModelKind;
use crate::spec::normalize::{chains, NormalizedSpec};
use crate::spec::target::{TargetValue, Tolerance};

impl NormalizedSpec {
    /// Whether `new` extends this point: the same lattice steady-state point
    /// with an open-ended average (no fixed window), every target of the same observables and
    /// kind and no looser, the budget no smaller. Such a point's run goes through the same
    /// checks at the same lengths, each failing whenever this one's did, so going on from this
    /// point's final snapshot gives the bits of a run of `new` from its start.
    pub fn check_extension(&self, new: &NormalizedSpec) -> Result<(), ParamError> {
        let (scene, model) = (self.scene.unwrap_or_default(), self.model.unwrap_or(ModelKind::OneSite));
        if !chains(scene, model) || self.window_strain.is_some() || self.window_time.is_some() {
            return Err(ParamError::new(
                "window_strain",
                format!(
                    "only a lattice point that averages until its targets are met (no fixed window) can be extended; this one is scene {} with a fixed window or model one_site",
                    scene.name()
                ),
            ));
        }
        let strip = |s: &PointSpec| PointSpec { target: None, max_strain: None, max_time: None, ..s.clone() };
        if strip(&self.0) != strip(&new.0) {
            return Err(ParamError::new(
                "target",
                "an extension changes only the targets (tighter) and the budget (larger: max_strain or max_time)",
            ));
        }
        for (name, old, given) in
            [("max_strain", self.max_strain, new.max_strain), ("max_time", self.max_time, new.max_time)]
        {
            if let (Some(old), Some(given)) = (old, given) {
                if given < old {
                    return Err(ParamError::new(
                        name,
                        format!("must be at least the point's {old} to extend it, got {given}"),
                    ));
                }
            }
        }
        let (old_targets, new_targets) =
            (self.target.clone().unwrap_or_default(), new.target.clone().unwrap_or_default());
        let names = |t: &BTreeMap<String, TargetValue>| t.keys().cloned().collect::<Vec<_>>().join(", ");
        if old_targets.keys().ne(new_targets.keys()) {
            return Err(ParamError::new(
                "target",
                format!("must name the point's observables ({}), got {}", names(&old_targets), names(&new_targets)),
            ));
        }
        for (name, old) in &old_targets {
            let field = format!("target.{name}");
            let (old, given) = (old.tolerance(), new_targets[name].tolerance());
            let (old, given) =
                (old.map_err(|e| ParamError::new(&field, e))?, given.map_err(|e| ParamError::new(&field, e))?);
            let tighter = match (old, given) {
                (Tolerance::Absolute(a), Tolerance::Absolute(b)) | (Tolerance::Relative(a), Tolerance::Relative(b)) => {
                    b <= a
                }
                _ => false,
            };
            if !tighter {
                return Err(ParamError::new(
                    &field,
                    format!("must be no looser than the point's {old:?}, and of its kind (absolute or relative), got {given:?}"),
                ));
            }
        }
        Ok(())
    }
}
