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
    }
}
