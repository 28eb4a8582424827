//! What a finished point returns: its parameters, seed and solver version, scalar observables
//! with their errors, the decimated time series and the requested maps.

use crate::observe::SeriesRow;
use crate::spec::PointSpec;

/// A scalar observable: a mean with its standard error when one could be estimated.
#[derive(Debug, Clone, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct Scalar {
    pub name: String,
    pub value: f64,
    pub error: Option<f64>,
}

/// An `L x L` field, row-major (`values[i * L + j]`, `i` along x).
#[derive(Debug, Clone, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct FieldMap {
    pub name: String,
    pub l: usize,
    pub values: Vec<f64>,
}

/// A curve `y(x)` a scene measured (e.g. shear-band width against strain).
#[derive(Debug, Clone, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct Curve {
    pub name: String,
    pub x: String,
    pub y: String,
    pub points: Vec<[f64; 2]>,
}

/// What a scene produced; [`crate::run::run_point`] adds the spec, seed and version.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct SceneResult {
    pub scalars: Vec<Scalar>,
    pub stationary: Option<bool>,
    pub warnings: Vec<String>,
    pub steps: u64,
    pub series: Vec<SeriesRow>,
    pub maps: Vec<FieldMap>,
    pub curves: Vec<Curve>,
}

/// The result of one point.
#[derive(Debug, Clone, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct Outcome {
    pub solver_version: String,
    /// The point with every default filled in.
    pub spec: PointSpec,
    pub seed: u64,
    pub scalars: Vec<Scalar>,
    /// Whether the first and second halves of the averaging window agree within their errors.
    pub stationary: Option<bool>,
    pub warnings: Vec<String>,
    pub steps: u64,
    pub series: Vec<SeriesRow>,
    pub maps: Vec<FieldMap>,
    #[cfg_attr(feature = "serde", serde(default))]
    pub curves: Vec<Curve>,
}

impl Scalar {
    pub fn new(name: &str, value: f64, error: Option<f64>) -> Self {
        Self { name: name.to_string(), value, error }
    }
}

impl Outcome {
    /// The scalar called `name`.
    pub fn scalar(&self, name: &str) -> Option<&Scalar> {
        self.scalars.iter().find(|s| s.name == name)
    }

    /// The map called `name`.
    pub fn map(&self, name: &str) -> Option<&FieldMap> {
        self.maps.iter().find(|m| m.name == name)
    }

    /// Every number in the outcome is finite (a non-finite one is a bug, never a result).
    pub fn all_finite(&self) -> bool {
        self.scalars.iter().all(|s| s.value.is_finite() && s.error.is_none_or(f64::is_finite))
            && self.series.iter().all(|r| r.values().iter().all(|v| v.is_finite()))
            && self.maps.iter().all(|m| m.values.iter().all(|v| v.is_finite()))
            && self.curves.iter().all(|c| c.points.iter().flatten().all(|v| v.is_finite()))
    }
}
