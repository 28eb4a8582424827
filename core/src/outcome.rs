//! What a finished point returns: its parameters, seed and solver version, scalar observables
//! with their errors, the decimated time series and the requested maps.

use crate::integrator::Integrator;
use crate::observe::SeriesRow;
use crate::spec::PointSpec;

/// A scalar observable: a mean with its standard error when one could be estimated, and for a
/// time average the correlation behind that error.
#[derive(Debug, Clone, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct Scalar {
    pub name: String,
    pub value: f64,
    pub error: Option<f64>,
    /// Integrated autocorrelation time the error implies, in the run's unit (strain, or time
    /// under stress control): the variance of the mean is `var * 2 tau / span` per replica.
    #[cfg_attr(feature = "serde", serde(default, skip_serializing_if = "Option::is_none"))]
    pub tau: Option<f64>,
    /// Independent samples the error is worth, all replicas together.
    #[cfg_attr(feature = "serde", serde(default, skip_serializing_if = "Option::is_none"))]
    pub n_eff: Option<f64>,
    /// For a monitored time average of a lattice: how much a run twice as long would move the
    /// mean, from the drift across the averaged part if the mean ages as the logarithm of the
    /// strain ([`stats::ageing`]). A systematic error, apart from `error` (the statistical one,
    /// which the spread of seeds measures); against a longer run, quote
    /// `hypot(error, systematic)`.
    ///
    /// [`stats::ageing`]: crate::stats::ageing
    #[cfg_attr(feature = "serde", serde(default, skip_serializing_if = "Option::is_none"))]
    pub systematic: Option<f64>,
}

/// How a run reached and measured its steady state.
#[derive(Debug, Clone, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct Convergence {
    /// Whether the steady state was detected within the budget (the steady part at least as long
    /// as the transient before it and as the least window), and the averaged part lies in it.
    pub converged: bool,
    /// The unit of every span here: `"strain"`, or `"time"` under stress control.
    pub unit: String,
    /// Where the detected steady state starts, from the start of the run (or of the annealed
    /// scene's preparation).
    pub equilibration: f64,
    /// How far each replica ran in the phase that found and averaged the steady state.
    pub run: f64,
    /// The most it could have run (`max_strain` or `max_time`).
    pub budget: f64,
    pub replicas: u32,
    /// Start and end of the averaged part.
    pub window: [f64; 2],
    /// Whether every target error was met (`None` without targets).
    pub target_met: Option<bool>,
    /// Why the run stopped: `"steady"` (converged and every target met), `"budget"` (spent
    /// first), or `"fixed"` (the spans were given).
    pub stopped: String,
    /// The chance that a run of the same parameters and another seed stops at another doubling
    /// (0 for a run at its budget or with fixed spans): the mixture of windows that makes is in
    /// each monitored mean's error ([`stats::stopping`]).
    ///
    /// [`stats::stopping`]: crate::stats::stopping
    #[cfg_attr(feature = "serde", serde(default))]
    pub stop_chance: f64,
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
    pub convergence: Option<Convergence>,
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
    /// How the run reached its steady state (`None` for scenes without one).
    #[cfg_attr(feature = "serde", serde(default))]
    pub convergence: Option<Convergence>,
    pub warnings: Vec<String>,
    pub steps: u64,
    pub series: Vec<SeriesRow>,
    pub maps: Vec<FieldMap>,
    #[cfg_attr(feature = "serde", serde(default))]
    pub curves: Vec<Curve>,
}

impl Scalar {
    pub fn new(name: &str, value: f64, error: Option<f64>) -> Self {
        Self { name: name.to_string(), value, error, tau: None, n_eff: None, systematic: None }
    }

    /// The error to compare with a longer run's mean: the statistical and systematic errors in
    /// quadrature.
    pub fn total_error(&self) -> Option<f64> {
        self.error.map(|e| e.hypot(self.systematic.unwrap_or(0.0)))
    }
}

impl Outcome {
    /// The scalar called `name`.
    pub fn scalar(&self, name: &str) -> Option<&Scalar> {
        self.scalars.iter().find(|s| s.name == name)
    }

    /// The site-steps the run took: steps per replica x sites x force evaluations per step x
    /// replicas, the unit [`crate::spec::Point::site_steps`] plans a point's cost in (a one-site
    /// point is one site; the quasi-static `local_friction` takes no steps).
    pub fn site_steps(&self) -> u64 {
        let s = &self.spec;
        let sites = s.l.map_or(1, |l| l.unsigned_abs().pow(2));
        let stages = s.integrator.map_or(1, Integrator::stages);
        self.steps * sites * stages * u64::from(s.replicas.unwrap_or(1))
    }

    /// The map called `name`.
    pub fn map(&self, name: &str) -> Option<&FieldMap> {
        self.maps.iter().find(|m| m.name == name)
    }

    /// Every number in the outcome is finite (a non-finite one is a bug, never a result).
    pub fn all_finite(&self) -> bool {
        let opt = |v: Option<f64>| v.is_none_or(f64::is_finite);
        self.scalars
            .iter()
            .all(|s| s.value.is_finite() && opt(s.error) && opt(s.tau) && opt(s.n_eff) && opt(s.systematic))
            && self.convergence.as_ref().is_none_or(|c| {
                [c.equilibration, c.run, c.budget, c.window[0], c.window[1]].iter().all(|v| v.is_finite())
            })
            && self.series.iter().all(|r| r.values().iter().all(|v| v.is_finite()))
            && self.maps.iter().all(|m| m.values.iter().all(|v| v.is_finite()))
            && self.curves.iter().all(|c| c.points.iter().flatten().all(|v| v.is_finite()))
    }
}
