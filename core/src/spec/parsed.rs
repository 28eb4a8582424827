//! A point parsed once: its normalized spec (what is hashed, stored and sent) and the typed
//! [`Point`] validated from it, made together so that neither is computed again downstream nor
//! dropped on the way.

use std::borrow::Cow;
use std::ops::Deref;

use crate::params::ParamError;
use crate::spec::fields::PointSpec;
use crate::spec::normalize::NormalizedSpec;
use crate::spec::point::Point;

/// A normalized spec and the point it validates into. Made only from
/// [`PointSpec::normalized`] and [`NormalizedSpec::validate`] (by [`PointSpec::point`], or by
/// [`NormalizedPoint::from_normalized`] for a spec read back from a store or a wire), so that
/// holding one means both succeeded. It serializes as its normalized spec: the canonical JSON a
/// point's key hashes.
#[derive(Debug, Clone, PartialEq)]
pub struct NormalizedPoint {
    spec: NormalizedSpec,
    point: Point,
}

impl NormalizedPoint {
    /// The normalized spec.
    pub fn spec(&self) -> &NormalizedSpec {
        &self.spec
    }

    /// The validated point.
    pub fn point(&self) -> &Point {
        &self.point
    }

    pub fn into_parts(self) -> (NormalizedSpec, Point) {
        (self.spec, self.point)
    }

    /// A spec that is normalized already (one stored by the server or sent in a lease), checked:
    /// it validates and normalizing it again changes nothing. A spec that is not a fixed point of
    /// [`PointSpec::normalized`] (written by another solver version, or edited) is refused.
    pub fn from_normalized(spec: PointSpec) -> Result<Self, ParamError> {
        let point = spec.point()?;
        if point.spec.0 != spec {
            return Err(ParamError::new(
                "spec",
                "is not a normalized point spec: normalizing it changes it (written by another solver version?)",
            ));
        }
        Ok(point)
    }
}

impl Deref for NormalizedPoint {
    type Target = NormalizedSpec;
    fn deref(&self) -> &NormalizedSpec {
        &self.spec
    }
}

#[cfg(feature = "serde")]
impl serde::Serialize for NormalizedPoint {
    fn serialize<S: serde::Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        self.spec.serialize(serializer)
    }
}

impl NormalizedSpec {
    /// [`NormalizedSpec::validate`], keeping the spec with the point.
    pub fn into_point(self) -> Result<NormalizedPoint, ParamError> {
        let point = self.validate()?;
        Ok(NormalizedPoint { spec: self, point })
    }
}

impl PointSpec {
    /// The spec normalized and validated, once: what the server stores and a run runs.
    pub fn point(&self) -> Result<NormalizedPoint, ParamError> {
        self.normalized()?.into_point()
    }
}

/// What a run may be given: a spec as written (normalized and validated on the way) or a
/// [`NormalizedPoint`] parsed already (borrowed as it is, not normalized again).
pub trait AsPoint {
    fn as_point(&self) -> Result<Cow<'_, NormalizedPoint>, ParamError>;
}

impl AsPoint for PointSpec {
    fn as_point(&self) -> Result<Cow<'_, NormalizedPoint>, ParamError> {
        self.point().map(Cow::Owned)
    }
}

impl AsPoint for NormalizedPoint {
    fn as_point(&self) -> Result<Cow<'_, NormalizedPoint>, ParamError> {
        Ok(Cow::Borrowed(self))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::spec::kinds::{ModelKind, SceneKind};

    /// Every scene's default point, read back from its normalized spec, is the same point; a spec
    /// that normalizing would change is refused.
    #[test]
    fn a_normalized_spec_reads_back_as_the_same_point_and_only_it() {
        for scene in SceneKind::ALL {
            let model = scene.model().unwrap_or(ModelKind::Lattice);
            let written = PointSpec { scene: Some(scene), model: Some(model), ..Default::default() };
            let point = written.point().expect("a scene's defaults are valid");
            let read = NormalizedPoint::from_normalized(point.spec().clone().into_spec()).expect("a fixed point");
            assert_eq!(read, point, "{}", scene.name());
            let e = NormalizedPoint::from_normalized(written).expect_err("not normalized");
            assert_eq!(e.field, "spec");
        }
    }
}
