//! The point specification: what a user writes (flat, every field optional but `model`), its
//! defaults, and its validation into a [`Point`] of typed parameters that cannot be wrong.
//!
//! Fields that do not apply to the chosen model or control mode are refused rather than ignored,
//! so a typo or a misplaced parameter never silently changes what runs.

use crate::integrator::Integrator;
use crate::lattice::LatticeParams;
use crate::one_site::OneSiteParams;
use crate::params::{in_range, lattice_dt_bound, limits, one_site_dt_bound, Drive, Material, ParamError, SystemSize};
use crate::potential::PotentialKind;
pub use crate::preset::Preset;
pub use crate::real::Precision;
use std::collections::BTreeMap;

/// Which model a point runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize), serde(rename_all = "snake_case"))]
pub enum ModelKind {
    OneSite,
    Lattice,
}

/// Strain control (rate `gd` imposed) or stress control (`sigma` imposed).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize), serde(rename_all = "snake_case"))]
pub enum Control {
    #[default]
    Strain,
    Stress,
}

/// What a point runs: the protocol and what it reports (MODEL.md §3).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize), serde(rename_all = "snake_case"))]
pub enum SceneKind {
    /// A transient, then an averaging window: means with errors, series, maps on request.
    #[default]
    SteadyState,
    /// Fig. 2: one-site sigma and e1 against gd.
    OneSiteFlowCurve,
    /// Fig. 3: lattice sigma and e1 against gd (means only).
    FlowCurve,
    /// Fig. 4-5: angle of maximum correlation of slip in consecutive strain windows.
    SlipOrientation,
    /// Fig. 6: slow-rate flow stress as sigma_c(p).
    FailureEnvelope,
    /// Sec. III: one-site sigma_c(p) with the stochastic potential (local friction angle).
    LocalFriction,
    /// Fig. 7: long-window maps and a non-uniformity number.
    NonUniformYielding,
    /// Fig. 8-10: steady state, annealing of e0, then loading: overshoot and shear band.
    Annealed,
}

impl SceneKind {
    pub const ALL: [SceneKind; 8] = [
        Self::SteadyState,
        Self::OneSiteFlowCurve,
        Self::FlowCurve,
        Self::SlipOrientation,
        Self::FailureEnvelope,
        Self::LocalFriction,
        Self::NonUniformYielding,
        Self::Annealed,
    ];

    pub fn name(self) -> &'static str {
        match self {
            Self::SteadyState => "steady_state",
            Self::OneSiteFlowCurve => "one_site_flow_curve",
            Self::FlowCurve => "flow_curve",
            Self::SlipOrientation => "slip_orientation",
            Self::FailureEnvelope => "failure_envelope",
            Self::LocalFriction => "local_friction",
            Self::NonUniformYielding => "non_uniform_yielding",
            Self::Annealed => "annealed",
        }
    }

    /// The model the scene runs (`None`: the point chooses).
    pub fn model(self) -> Option<ModelKind> {
        match self {
            Self::SteadyState => None,
            Self::OneSiteFlowCurve | Self::LocalFriction => Some(ModelKind::OneSite),
            _ => Some(ModelKind::Lattice),
        }
    }
}

/// How `local_friction` measures the element's critical stress.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize), serde(rename_all = "snake_case"))]
pub enum Critical {
    /// The yield stress of the equilibrium branch, averaged over the basins (no time stepping).
    #[default]
    QuasiStatic,
    /// The flow stress at a slow fixed rate through the spring `k`, averaged over a long window.
    Flow,
}

/// Maps a lattice point can return.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize), serde(rename_all = "snake_case"))]
pub enum MapKind {
    /// `e2(end) - e2(start)` of the averaging window, divided by the nominal strain (1 = nominal).
    AccumulatedE2,
    /// `e1` at the end of the window.
    E1,
    /// Basin jumps per site during the window.
    Activity,
}

impl MapKind {
    pub fn name(self) -> &'static str {
        match self {
            Self::AccumulatedE2 => "accumulated_e2",
            Self::E1 => "e1",
            Self::Activity => "activity",
        }
    }
}

/// A point as a user writes it. `None` means "the default for this scene and model".
#[derive(Debug, Clone, PartialEq, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize), serde(deny_unknown_fields))]
pub struct PointSpec {
    #[cfg_attr(feature = "serde", serde(skip_serializing_if = "Option::is_none"))]
    pub scene: Option<SceneKind>,
    pub model: Option<ModelKind>,
    #[cfg_attr(feature = "serde", serde(skip_serializing_if = "Option::is_none"))]
    pub seed: Option<u64>,
    /// The speed/accuracy trade that fills `dt`, `integrator`, `precision` and the averaging
    /// windows left unset.
    #[cfg_attr(feature = "serde", serde(skip_serializing_if = "Option::is_none"))]
    pub preset: Option<Preset>,
    #[cfg_attr(feature = "serde", serde(skip_serializing_if = "Option::is_none"))]
    pub alpha: Option<f64>,
    #[cfg_attr(feature = "serde", serde(rename = "B", skip_serializing_if = "Option::is_none"))]
    pub b: Option<f64>,
    #[cfg_attr(feature = "serde", serde(skip_serializing_if = "Option::is_none"))]
    pub p: Option<f64>,
    #[cfg_attr(feature = "serde", serde(skip_serializing_if = "Option::is_none"))]
    pub control: Option<Control>,
    #[cfg_attr(feature = "serde", serde(skip_serializing_if = "Option::is_none"))]
    pub gd: Option<f64>,
    #[cfg_attr(feature = "serde", serde(skip_serializing_if = "Option::is_none"))]
    pub sigma: Option<f64>,
    #[cfg_attr(feature = "serde", serde(skip_serializing_if = "Option::is_none"))]
    pub k: Option<f64>,
    #[cfg_attr(feature = "serde", serde(skip_serializing_if = "Option::is_none"))]
    pub potential: Option<PotentialKind>,
    #[cfg_attr(feature = "serde", serde(rename = "L", skip_serializing_if = "Option::is_none"))]
    pub l: Option<i64>,
    #[cfg_attr(feature = "serde", serde(skip_serializing_if = "Option::is_none"))]
    pub dt: Option<f64>,
    #[cfg_attr(feature = "serde", serde(skip_serializing_if = "Option::is_none"))]
    pub integrator: Option<Integrator>,
    /// Lattice: the precision of forces, rates and FFTs (the state is always `f64`).
    #[cfg_attr(feature = "serde", serde(skip_serializing_if = "Option::is_none"))]
    pub precision: Option<Precision>,
    #[cfg_attr(feature = "serde", serde(skip_serializing_if = "Option::is_none"))]
    pub transient_strain: Option<f64>,
    #[cfg_attr(feature = "serde", serde(skip_serializing_if = "Option::is_none"))]
    pub window_strain: Option<f64>,
    #[cfg_attr(feature = "serde", serde(skip_serializing_if = "Option::is_none"))]
    pub transient_time: Option<f64>,
    #[cfg_attr(feature = "serde", serde(skip_serializing_if = "Option::is_none"))]
    pub window_time: Option<f64>,
    /// Lattice: independent replicas of the run (replica 0 seeded by `seed`, the others by
    /// streams of it), averaged into one result whose error includes their spread.
    #[cfg_attr(feature = "serde", serde(skip_serializing_if = "Option::is_none"))]
    pub replicas: Option<u32>,
    /// Lattice, strain control: the most strain a replica runs looking for its steady state
    /// (and, without a fixed `window_strain`, averaging it).
    #[cfg_attr(feature = "serde", serde(skip_serializing_if = "Option::is_none"))]
    pub max_strain: Option<f64>,
    /// Lattice, stress control: the most time a replica runs.
    #[cfg_attr(feature = "serde", serde(skip_serializing_if = "Option::is_none"))]
    pub max_time: Option<f64>,
    /// Lattice, strain control: the strain of a replica's first run; a run that has not reached
    /// its steady state (or targets) doubles, up to `max_strain`.
    #[cfg_attr(feature = "serde", serde(skip_serializing_if = "Option::is_none"))]
    pub min_strain: Option<f64>,
    /// Lattice, stress control: the time of a replica's first run.
    #[cfg_attr(feature = "serde", serde(skip_serializing_if = "Option::is_none"))]
    pub min_time: Option<f64>,
    /// Lattice: the standard error wanted per observable, absolute (`1e-4`) or relative
    /// (`"0.5%"`). An open-ended average goes on until every one is met or the budget is spent;
    /// every lattice run judges its steady state at this precision (a relaxation or drift that
    /// moves a mean by less than half its target is accepted, and reported).
    #[cfg_attr(feature = "serde", serde(skip_serializing_if = "Option::is_none"))]
    pub target: Option<BTreeMap<String, TargetValue>>,
    #[cfg_attr(feature = "serde", serde(skip_serializing_if = "Option::is_none"))]
    pub series_points: Option<u32>,
    #[cfg_attr(feature = "serde", serde(skip_serializing_if = "Option::is_none"))]
    pub maps: Option<Vec<MapKind>>,
    /// slip_orientation: number of consecutive windows of `window_strain`.
    #[cfg_attr(feature = "serde", serde(skip_serializing_if = "Option::is_none"))]
    pub windows: Option<u32>,
    /// annealed: strain of the steady state prepared at `gd` before annealing; without it the
    /// preparation runs until its steady state is detected (within `max_strain`).
    #[cfg_attr(feature = "serde", serde(skip_serializing_if = "Option::is_none"))]
    pub prep_strain: Option<f64>,
    /// annealed: duration of the annealing at gd = 0.
    #[cfg_attr(feature = "serde", serde(skip_serializing_if = "Option::is_none"))]
    pub anneal_time: Option<f64>,
    /// annealed: diffusion constant of `de0/dt = D lap e0`.
    #[cfg_attr(feature = "serde", serde(skip_serializing_if = "Option::is_none"))]
    pub anneal_diffusion: Option<f64>,
    /// annealed: finish at the uniform-e0 limit (e0 set to its mean after diffusing).
    #[cfg_attr(feature = "serde", serde(skip_serializing_if = "Option::is_none"))]
    pub anneal_uniform: Option<bool>,
    /// annealed: strain applied at `gd` after annealing.
    #[cfg_attr(feature = "serde", serde(skip_serializing_if = "Option::is_none"))]
    pub load_strain: Option<f64>,
    /// annealed: strain width of the map windows A, B, C.
    #[cfg_attr(feature = "serde", serde(skip_serializing_if = "Option::is_none"))]
    pub map_window: Option<f64>,
    /// local_friction: how the critical stress is measured.
    #[cfg_attr(feature = "serde", serde(skip_serializing_if = "Option::is_none"))]
    pub critical: Option<Critical>,
    /// Lattice steady-state scenes: the identity of the point whose end state this one starts
    /// from (`"point <16 hex digits>"`, [`crate::snapshot::identity_of`]), instead of the
    /// uniform start: a chain along one axis (a rate down-sweep) pays the transient from the
    /// uniform state once. Part of the point: dedup stays exact.
    #[cfg_attr(feature = "serde", serde(skip_serializing_if = "Option::is_none"))]
    pub start_from: Option<String>,
}

/// A point spec with every default filled in and every field that does not apply refused: made
/// only by [`PointSpec::normalized`], so what is validated, hashed and run is normalized exactly
/// once. It serializes as the spec it wraps (the canonical JSON a point's key hashes).
#[derive(Debug, Clone, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize), serde(transparent))]
pub struct NormalizedSpec(PointSpec);

impl std::ops::Deref for NormalizedSpec {
    type Target = PointSpec;
    fn deref(&self) -> &PointSpec {
        &self.0
    }
}

impl NormalizedSpec {
    /// The spec itself (for a reply or an outcome, which carry the normalized fields as written).
    pub fn into_spec(self) -> PointSpec {
        self.0
    }
}

/// How long a phase lasts: a strain (strain control) or a time (stress control).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Span {
    Strain(f64),
    Time(f64),
}

/// A target error as written: a number (absolute) or a text, `"0.5%"` (relative) or a number.
#[derive(Debug, Clone, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize), serde(untagged))]
pub enum TargetValue {
    Absolute(f64),
    Text(String),
}

impl TargetValue {
    /// The canonical form: numbers as numbers, percentages as the shortest `"x%"`; text that
    /// is neither is kept for [`TargetValue::tolerance`] to refuse.
    pub fn normalized(self) -> Self {
        match self.tolerance() {
            Ok(Tolerance::Absolute(a)) => Self::Absolute(a),
            Ok(Tolerance::Relative(r)) => Self::Text(format!("{}%", r * 100.0)),
            Err(_) => self,
        }
    }

    /// The tolerance written, or why it is not one.
    pub fn tolerance(&self) -> Result<Tolerance, String> {
        let positive = |v: f64, what: &str| {
            if v.is_finite() && v > 0.0 {
                Ok(v)
            } else {
                Err(format!("{what} must be a finite number above 0"))
            }
        };
        match self {
            Self::Absolute(a) => positive(*a, "an absolute error").map(Tolerance::Absolute),
            Self::Text(t) => {
                let t = t.trim();
                if let Some(pct) = t.strip_suffix('%') {
                    let v: f64 = pct.trim().parse().map_err(|_| format!("{t:?} is not a percentage"))?;
                    let v = positive(v, "a relative error")?;
                    if v > 100.0 {
                        return Err(format!("a relative error must be in (0%, 100%], got {t}"));
                    }
                    Ok(Tolerance::Relative(v / 100.0))
                } else {
                    let v: f64 =
                        t.parse().map_err(|_| format!("{t:?} is neither a number nor a percentage like \"0.5%\""))?;
                    positive(v, "an absolute error").map(Tolerance::Absolute)
                }
            }
        }
    }
}

/// How small an error must be.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Tolerance {
    Absolute(f64),
    /// A fraction of the value's magnitude (`"0.5%"` is 0.005).
    Relative(f64),
}

impl Tolerance {
    /// The largest error the tolerance allows for a mean `value`.
    pub fn bound(self, value: f64) -> f64 {
        match self {
            Self::Absolute(a) => a,
            Self::Relative(r) => r * value.abs(),
        }
    }
}

/// The observables a target may name: the headline scalars of the averaging scenes.
pub const TARGET_OBSERVABLES: [&str; 4] = ["sigma", "gd", "e1", "energy"];

/// A target error for one observable.
#[derive(Debug, Clone, PartialEq)]
pub struct Target {
    /// The scalar's name (one of [`TARGET_OBSERVABLES`]).
    pub observable: &'static str,
    pub tolerance: Tolerance,
}

/// How a lattice run reaches its steady state and how long it measures it; a one-site run's
/// transient and window are always fixed.
#[derive(Debug, Clone, PartialEq)]
pub struct Protocol {
    /// Discarded start: fixed, or `None` for the end of the transient detected from the series.
    pub transient: Option<Span>,
    /// Measured part: fixed (for slip_orientation each of the consecutive windows, for
    /// non_uniform_yielding and steady-state maps the maps' window), or `None` to average
    /// until the targets are met.
    pub window: Option<Span>,
    /// The first run of a replica (from the start, the given transient included): a run that
    /// has not reached its steady state (or its targets) doubles, up to the budget.
    pub first_run: Span,
    /// The most a replica runs looking for the steady state and, without a fixed window,
    /// averaging it.
    pub budget: Span,
    pub targets: Vec<Target>,
    pub replicas: u32,
}

impl Protocol {
    /// A protocol of fixed spans, one replica, no targets (the one-site model's).
    pub fn fixed(transient: Span, window: Span) -> Self {
        let budget = match (transient, window) {
            (Span::Strain(a), Span::Strain(b)) => Span::Strain(a + b),
            (Span::Time(a), Span::Time(b)) => Span::Time(a + b),
            _ => window,
        };
        Self {
            transient: Some(transient),
            window: Some(window),
            first_run: budget,
            budget,
            targets: Vec::new(),
            replicas: 1,
        }
    }
}

/// The annealed-sample protocol (Fig. 8-10).
#[derive(Debug, Clone, PartialEq)]
pub struct AnnealProtocol {
    /// Strain of the steady state prepared at the loading rate: fixed, or `None` to run until
    /// the steady state is detected (runs of `min_strain`, doubled up to `max_strain`).
    pub prep: Protocol,
    /// Time of annealing at gd = 0 with `de0/dt = D lap e0`.
    pub anneal_time: f64,
    pub diffusion: f64,
    /// Set e0 to its mean after diffusing (the paper's long-annealing limit).
    pub uniform: bool,
    pub load_strain: f64,
    /// Width of the map windows A, B, C.
    pub map_window: f64,
}

/// What a validated point runs.
#[derive(Debug, Clone, PartialEq)]
pub enum PointRun {
    OneSite {
        params: OneSiteParams,
        protocol: Protocol,
    },
    /// `local_friction` by quasi-static yielding: no dynamics, only the material.
    LocalYield {
        material: Material,
    },
    Lattice {
        params: LatticeParams,
        protocol: Protocol,
        maps: Vec<MapKind>,
    },
    Slip {
        params: LatticeParams,
        protocol: Protocol,
        windows: u32,
    },
    Annealed {
        params: LatticeParams,
        protocol: AnnealProtocol,
    },
}

/// A validated point.
#[derive(Debug, Clone, PartialEq)]
pub struct Point {
    pub scene: SceneKind,
    pub seed: u64,
    /// Rows of the decimated time series over the whole run (0 for none).
    pub series_points: u32,
    pub run: PointRun,
}

/// Most replicas a point may ask for.
pub const MAX_REPLICAS: u32 = 64;

/// Most site-steps a point may ask for (a few hours on one core).
pub const MAX_SITE_STEPS: f64 = 2e12;
/// Most series rows a point may ask for.
pub const MAX_SERIES_POINTS: u32 = 100_000;
/// Most slip windows a point may ask for.
pub const MAX_WINDOWS: u32 = 10_000;
/// Largest `anneal_diffusion * dt` allowed (the annealing integrates the diffusion explicitly).
pub const MAX_DIFFUSION_DT: f64 = 0.2;

/// Defaults (MODEL.md §1-§3): lattice `B = 4`, one-site `B = 1`, `k = 0.1`, `dt = 0.01`.
pub mod defaults {
    pub const SEED: u64 = 1;
    pub const GD: f64 = 0.1;
    pub const K: f64 = 0.1;
    pub const B_ONE_SITE: f64 = 1.0;
    pub const B_LATTICE: f64 = 4.0;
    pub const L: i64 = 32;
    pub const SERIES_POINTS: u32 = 500;
    /// One-site spans, in periods of the potential.
    pub const ONE_SITE_TRANSIENT_PERIODS: f64 = 5.0;
    pub const ONE_SITE_WINDOW_PERIODS: f64 = 50.0;
    pub const LATTICE_WINDOW_STRAIN: f64 = 2.0;
    /// Stress-control spans, in time units.
    pub const TRANSIENT_TIME: f64 = 100.0;
    pub const WINDOW_TIME: f64 = 1000.0;
    /// Slip orientation: windows of 0.2 strain, ten of them.
    pub const SLIP_WINDOW_STRAIN: f64 = 0.2;
    pub const SLIP_WINDOWS: u32 = 10;
    /// Failure envelope: the slow rate whose flow stress stands for sigma_c.
    pub const ENVELOPE_GD: f64 = 0.003;
    /// Local friction: one site with the lattice's B, driven slowly over ~2000 basins.
    pub const LOCAL_FRICTION_GD: f64 = 0.001;
    pub const LOCAL_FRICTION_TRANSIENT_STRAIN: f64 = 15.0;
    pub const LOCAL_FRICTION_WINDOW_STRAIN: f64 = 3000.0;
    /// Non-uniform yielding: Fig. 7's 128^2 at gd = 0.1 over a long window.
    pub const NON_UNIFORM_L: i64 = 128;
    pub const NON_UNIFORM_WINDOW_STRAIN: f64 = 5.0;
    /// Annealed samples.
    pub const ANNEAL_GD: f64 = 0.001;
    pub const ANNEAL_L: i64 = 64;
    pub const ANNEAL_TIME: f64 = 100.0;
    pub const ANNEAL_DIFFUSION: f64 = 0.2;
    pub const LOAD_STRAIN: f64 = 1.0;
    pub const MAP_WINDOW: f64 = 0.1;
}

/// The first run of a chained point (`start_from`), as a fraction of the preset's: it starts
/// near its steady state, and the checks double the run while they fail.
pub const CHAINED_FIRST_RUN: f64 = 0.25;
/// From this `alpha` on, a chained point's first run is the preset's whole first run: the
/// volume-shear coupling keeps the state handed on from the faster rate (dilated) for strains
/// longer than a quarter run, flat to every check (docs/CONTINUATION.md: at alpha = 0.4, L = 64,
/// gd 1 -> 0.3, a first run of 25 stopped 3.9 % high, 7 errors from the reference, with the volume
/// 5 % above its steady value); the lattice started uniform has long-lived states there too
/// ([`crate::preset::Preset::min_strain`]).
pub const CHAINED_LONG_LIVED_ALPHA: f64 = 0.3;

/// Whether points of `scene` may start from another's end state and hand on their own: those
/// that reach a lattice's steady state and average it ([`crate::scenes::steady`]).
pub fn chains(scene: SceneKind, model: ModelKind) -> bool {
    model == ModelKind::Lattice
        && matches!(
            scene,
            SceneKind::SteadyState | SceneKind::FlowCurve | SceneKind::FailureEnvelope | SceneKind::NonUniformYielding
        )
}

/// [`chains`], or why a point of `scene` and `model` cannot continue from another's end state.
pub fn can_chain(scene: SceneKind, model: ModelKind) -> Result<(), ParamError> {
    if !chains(scene, model) {
        return Err(ParamError::new(
            "start_from",
            format!(
                "not a parameter of scene {} with model {}: only lattice steady_state, flow_curve, failure_envelope and non_uniform_yielding points continue from another's end state",
                scene.name(),
                if model == ModelKind::Lattice { "lattice" } else { "one_site" }
            ),
        ));
    }
    Ok(())
}

fn check_start_from(scene: SceneKind, model: ModelKind, from: &str) -> Result<(), ParamError> {
    can_chain(scene, model)?;
    let hex = from.strip_prefix("point ").filter(|h| h.len() == 16 && h.bytes().all(|b| b.is_ascii_hexdigit()));
    if hex.is_none() {
        return Err(ParamError::new(
            "start_from",
            format!("must be a point's identity, \"point \" and 16 hex digits, got {from:?}"),
        ));
    }
    Ok(())
}

fn refuse_field<T>(field: &str, value: &Option<T>, why: &str) -> Result<(), ParamError> {
    match value {
        Some(_) => Err(ParamError::new(field, format!("not a parameter of {why}; remove it"))),
        None => Ok(()),
    }
}

/// Longest span (strain or time) of any phase.
pub const MAX_SPAN: f64 = 1e9;

fn span(field: &str, value: f64, allow_zero: bool) -> Result<f64, ParamError> {
    let v = in_range(field, value, 0.0, MAX_SPAN)?;
    if !allow_zero && v == 0.0 {
        return Err(ParamError::new(field, format!("must be in (0, {MAX_SPAN:e}], got {v}")));
    }
    Ok(v)
}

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

impl PointSpec {
    /// The spec with every default filled in; fields that do not apply are refused. Validation of
    /// values is not implied (call [`NormalizedSpec::validate`]).
    pub fn normalized(&self) -> Result<NormalizedSpec, ParamError> {
        use defaults::*;
        // Values are checked by `validate`; here a missing one only needs a stand-in.
        let get_f = |v: Option<f64>| v.unwrap_or(0.0);
        let scene = self.scene.unwrap_or_default();
        let model = match (scene.model(), self.model) {
            (Some(m), None) => m,
            (Some(m), Some(given)) if m != given => {
                let name = if m == ModelKind::Lattice { "lattice" } else { "one_site" };
                return Err(ParamError::new("model", format!("scene {} runs model {name} only", scene.name())));
            }
            (_, Some(given)) => given,
            (None, None) => return Err(ParamError::new("model", "required: one of \"one_site\", \"lattice\"")),
        };
        let control = self.control.unwrap_or_default();
        if control == Control::Stress && scene != SceneKind::SteadyState {
            return Err(ParamError::new(
                "control",
                format!("scene {} is strain-controlled; use steady_state for stress control", scene.name()),
            ));
        }
        let of_scene = format!("scene {}", scene.name());
        if scene != SceneKind::LocalFriction {
            refuse_field("critical", &self.critical, &of_scene)?;
        } else if self.critical.unwrap_or_default() == Critical::QuasiStatic {
            return self.normalized_quasi_static();
        }
        if scene != SceneKind::SlipOrientation {
            refuse_field("windows", &self.windows, &of_scene)?;
        }
        if let Some(from) = &self.start_from {
            check_start_from(scene, model, from)?;
        }
        if scene != SceneKind::Annealed {
            for (name, v) in [
                ("prep_strain", self.prep_strain),
                ("anneal_time", self.anneal_time),
                ("anneal_diffusion", self.anneal_diffusion),
                ("load_strain", self.load_strain),
                ("map_window", self.map_window),
            ] {
                refuse_field(name, &v, &of_scene)?;
            }
            refuse_field("anneal_uniform", &self.anneal_uniform, &of_scene)?;
        }
        let mut s = self.clone();
        s.scene = Some(scene);
        s.model = Some(model);
        s.control = Some(control);
        s.seed.get_or_insert(SEED);
        s.alpha.get_or_insert(0.0);
        s.p.get_or_insert(0.0);
        let preset = *s.preset.get_or_insert_with(Preset::default);
        let (factor, transient) = (preset.window_factor(), preset.transient_factor());
        s.integrator.get_or_insert(preset.integrator());
        s.series_points.get_or_insert(SERIES_POINTS);
        match control {
            Control::Strain => {
                refuse_field("sigma", &self.sigma, "strain control (set \"control\": \"stress\" to impose sigma)")?;
                refuse_field("transient_time", &self.transient_time, "strain control (use transient_strain)")?;
                refuse_field("window_time", &self.window_time, "strain control (use window_strain)")?;
                let gd = match scene {
                    SceneKind::FailureEnvelope => ENVELOPE_GD,
                    SceneKind::LocalFriction => LOCAL_FRICTION_GD,
                    SceneKind::Annealed => ANNEAL_GD,
                    _ => GD,
                };
                s.gd.get_or_insert(gd);
            }
            Control::Stress => {
                refuse_field("gd", &self.gd, "stress control (set \"control\": \"strain\" to impose gd)")?;
                refuse_field("transient_strain", &self.transient_strain, "stress control (use transient_time)")?;
                refuse_field("window_strain", &self.window_strain, "stress control (use window_time)")?;
                if self.sigma.is_none() {
                    return Err(ParamError::new("sigma", "required under stress control"));
                }
            }
        }
        match model {
            ModelKind::OneSite => {
                refuse_field("L", &self.l, "model one_site")?;
                refuse_field("maps", &self.maps, "model one_site")?;
                refuse_field("precision", &self.precision, "model one_site (it computes in f64)")?;
                let fixed = "model one_site (its spans are fixed: transient_strain and window_strain)";
                refuse_field("replicas", &self.replicas, fixed)?;
                refuse_field("max_strain", &self.max_strain, fixed)?;
                refuse_field("max_time", &self.max_time, fixed)?;
                refuse_field("min_strain", &self.min_strain, fixed)?;
                refuse_field("min_time", &self.min_time, fixed)?;
                refuse_field("target", &self.target, fixed)?;
                if control == Control::Stress {
                    s.transient_time.get_or_insert(transient * TRANSIENT_TIME);
                    s.window_time.get_or_insert(factor * WINDOW_TIME);
                }
                let (b, potential) = if scene == SceneKind::LocalFriction {
                    if self.potential.is_some_and(|p| p != PotentialKind::Stochastic) {
                        return Err(ParamError::new(
                            "potential",
                            "scene local_friction uses the stochastic potential only",
                        ));
                    }
                    // The lattice's B, so that phi0 describes one element of the lattice.
                    (B_LATTICE, PotentialKind::Stochastic)
                } else {
                    (B_ONE_SITE, PotentialKind::Smooth)
                };
                s.b.get_or_insert(b);
                let potential = *s.potential.get_or_insert(potential);
                if control == Control::Strain {
                    s.k.get_or_insert(K);
                    let (tr, win) = if scene == SceneKind::LocalFriction {
                        (LOCAL_FRICTION_TRANSIENT_STRAIN, LOCAL_FRICTION_WINDOW_STRAIN)
                    } else {
                        (ONE_SITE_TRANSIENT_PERIODS * potential.period(), ONE_SITE_WINDOW_PERIODS * potential.period())
                    };
                    s.transient_strain.get_or_insert(transient * tr);
                    s.window_strain.get_or_insert(factor * win);
                } else {
                    refuse_field("k", &self.k, "stress control (no spring)")?;
                }
                let bound =
                    one_site_dt_bound(get_f(s.b), get_f(s.alpha), potential.bounds(), s.k.unwrap_or(0.0).max(0.0));
                s.dt.get_or_insert(preset.dt_for(bound));
            }
            ModelKind::Lattice => {
                refuse_field("k", &self.k, "model lattice (the lattice has no spring)")?;
                refuse_field("potential", &self.potential, "model lattice (its basins are always stochastic)")?;
                s.b.get_or_insert(B_LATTICE);
                s.precision.get_or_insert(preset.precision());
                s.l.get_or_insert(match scene {
                    SceneKind::NonUniformYielding => NON_UNIFORM_L,
                    SceneKind::Annealed => ANNEAL_L,
                    SceneKind::FlowCurve | SceneKind::SlipOrientation => 64,
                    _ => L,
                });
                match scene {
                    SceneKind::SteadyState => {}
                    SceneKind::NonUniformYielding => {}
                    _ => refuse_field(
                        "maps",
                        &self.maps,
                        &format!("{of_scene} (it returns its own maps or none; use steady_state for maps)"),
                    )?,
                }
                if scene == SceneKind::NonUniformYielding {
                    s.maps.get_or_insert_with(|| vec![MapKind::AccumulatedE2, MapKind::E1, MapKind::Activity]);
                } else if scene == SceneKind::SteadyState {
                    s.maps.get_or_insert_with(Vec::new);
                }
                if let Some(m) = &mut s.maps {
                    m.sort();
                    m.dedup();
                }
                // Scenes that measure one sample's maps and curves run one replica.
                let single = matches!(scene, SceneKind::NonUniformYielding | SceneKind::Annealed);
                if single && self.replicas.is_some_and(|r| r != 1) {
                    return Err(ParamError::new(
                        "replicas",
                        format!("must be 1 for {of_scene} (it measures one sample's maps and curves)"),
                    ));
                }
                s.replicas.get_or_insert(if single { 1 } else { preset.replicas() });
                // A chained point starts near its steady state: its first run need only hold the
                // transient of the change and a window.
                let short = self.start_from.is_some() && get_f(s.alpha) < CHAINED_LONG_LIVED_ALPHA;
                let first_run_factor = if short { CHAINED_FIRST_RUN } else { 1.0 };
                match control {
                    Control::Strain => {
                        refuse_field("max_time", &self.max_time, "strain control (use max_strain)")?;
                        refuse_field("min_time", &self.min_time, "strain control (use min_strain)")?;
                        s.max_strain.get_or_insert(preset.max_strain());
                        s.min_strain.get_or_insert(preset.min_strain() * first_run_factor);
                    }
                    Control::Stress => {
                        refuse_field("max_strain", &self.max_strain, "stress control (use max_time)")?;
                        refuse_field("min_strain", &self.min_strain, "stress control (use min_time)")?;
                        s.max_time.get_or_insert(preset.max_time());
                        s.min_time.get_or_insert(preset.min_time() * first_run_factor);
                    }
                }
                let maps = s.maps.as_ref().is_some_and(|m| !m.is_empty());
                if scene == SceneKind::Annealed {
                    refuse_field("transient_strain", &self.transient_strain, "scene annealed (use prep_strain)")?;
                    refuse_field("window_strain", &self.window_strain, "scene annealed (use load_strain)")?;
                    s.anneal_time.get_or_insert(ANNEAL_TIME);
                    s.anneal_diffusion.get_or_insert(ANNEAL_DIFFUSION);
                    s.anneal_uniform.get_or_insert(true);
                    s.load_strain.get_or_insert(LOAD_STRAIN);
                    s.map_window.get_or_insert(MAP_WINDOW);
                } else {
                    // The transient is detected unless given. A window is fixed where it defines a
                    // measurement: the maps' window, one slip-correlation window (the preset scales
                    // their number); an average runs until its targets are met.
                    let window = match scene {
                        SceneKind::SlipOrientation => Some(SLIP_WINDOW_STRAIN),
                        SceneKind::NonUniformYielding => Some(NON_UNIFORM_WINDOW_STRAIN),
                        _ if maps => Some(factor * LATTICE_WINDOW_STRAIN),
                        _ => None,
                    };
                    match (control, window) {
                        (Control::Strain, Some(w)) => {
                            s.window_strain.get_or_insert(w);
                        }
                        (Control::Stress, Some(_)) => {
                            s.window_time.get_or_insert(factor * WINDOW_TIME);
                        }
                        _ => {}
                    }
                }
                // The targets set the precision at which the steady state is judged, and an
                // open-ended average runs until they are met.
                let target = self.target.clone().unwrap_or_else(|| preset.targets(control));
                s.target = Some(target.into_iter().map(|(k, v)| (k, v.normalized())).collect());
                if scene == SceneKind::SlipOrientation {
                    s.windows.get_or_insert(((factor * SLIP_WINDOWS as f64).round() as u32).max(1));
                }
                s.dt.get_or_insert(preset.dt_for(lattice_dt_bound(get_f(s.b), get_f(s.alpha))));
            }
        }
        Ok(NormalizedSpec(s))
    }

    /// `local_friction` by quasi-static yielding uses the material only: every field of the
    /// dynamics is refused rather than silently ignored.
    fn normalized_quasi_static(&self) -> Result<NormalizedSpec, ParamError> {
        let why = "local_friction with \"critical\": \"quasi_static\" (no time stepping; set \"critical\": \"flow\" to use it)";
        for (name, given) in [
            ("control", self.control.is_some()),
            ("gd", self.gd.is_some()),
            ("sigma", self.sigma.is_some()),
            ("k", self.k.is_some()),
            ("dt", self.dt.is_some()),
            ("integrator", self.integrator.is_some()),
            ("precision", self.precision.is_some()),
            ("transient_strain", self.transient_strain.is_some()),
            ("window_strain", self.window_strain.is_some()),
            ("transient_time", self.transient_time.is_some()),
            ("window_time", self.window_time.is_some()),
            ("replicas", self.replicas.is_some()),
            ("max_strain", self.max_strain.is_some()),
            ("max_time", self.max_time.is_some()),
            ("min_strain", self.min_strain.is_some()),
            ("min_time", self.min_time.is_some()),
            ("target", self.target.is_some()),
            ("L", self.l.is_some()),
            ("maps", self.maps.is_some()),
            ("windows", self.windows.is_some()),
            ("prep_strain", self.prep_strain.is_some()),
            ("anneal_time", self.anneal_time.is_some()),
            ("anneal_diffusion", self.anneal_diffusion.is_some()),
            ("anneal_uniform", self.anneal_uniform.is_some()),
            ("load_strain", self.load_strain.is_some()),
            ("map_window", self.map_window.is_some()),
            ("series_points", self.series_points.is_some_and(|n| n > 0)),
            ("start_from", self.start_from.is_some()),
        ] {
            if given {
                return Err(ParamError::new(name, format!("does not apply to {why}")));
            }
        }
        if self.potential.is_some_and(|p| p != PotentialKind::Stochastic) {
            return Err(ParamError::new("potential", "scene local_friction uses the stochastic potential only"));
        }
        Ok(NormalizedSpec(PointSpec {
            scene: Some(SceneKind::LocalFriction),
            model: Some(ModelKind::OneSite),
            seed: Some(self.seed.unwrap_or(defaults::SEED)),
            preset: Some(self.preset.unwrap_or_default()),
            alpha: Some(self.alpha.unwrap_or(0.0)),
            b: Some(self.b.unwrap_or(defaults::B_LATTICE)),
            p: Some(self.p.unwrap_or(0.0)),
            potential: Some(PotentialKind::Stochastic),
            series_points: Some(0),
            critical: Some(Critical::QuasiStatic),
            ..Default::default()
        }))
    }
}

impl NormalizedSpec {
    /// Validates the whole spec into typed parameters. The error names the first bad field.
    pub fn validate(&self) -> Result<Point, ParamError> {
        let s = self;
        let get = |v: Option<f64>| v.expect("filled by normalized");
        let scene = s.scene.unwrap_or_default();
        let material = Material::new(get(s.alpha), get(s.b), get(s.p))?;
        if s.critical == Some(Critical::QuasiStatic) {
            let (alpha, b) = (get(s.alpha), get(s.b));
            let least = crate::coupling::UNIQUE_E1 * alpha * alpha;
            if b <= least {
                return Err(ParamError::new(
                    "B",
                    format!(
                        "must exceed {least:.4} (= 1.54 alpha^2) for a unique volume equilibrium under \"critical\": \"quasi_static\", got {b}; use \"critical\": \"flow\""
                    ),
                ));
            }
            return Ok(Point {
                scene,
                seed: s.seed.unwrap_or_default(),
                series_points: 0,
                run: PointRun::LocalYield { material },
            });
        }
        let integrator = s.integrator.unwrap_or_default();
        let dt = get(s.dt);
        let series_points = s.series_points.unwrap_or_default();
        if series_points > MAX_SERIES_POINTS {
            return Err(ParamError::new(
                "series_points",
                format!("must be in [0, {MAX_SERIES_POINTS}], got {series_points}"),
            ));
        }
        let drive = match s.control.unwrap_or_default() {
            Control::Strain => {
                let gd = get(s.gd);
                Drive::strain(gd)?;
                if gd == 0.0 {
                    return Err(ParamError::new(
                        "gd",
                        format!("must be in (0, {}] for a point that is strained", limits::GD_MAX),
                    ));
                }
                Drive::Strain { gd }
            }
            Control::Stress => Drive::stress(get(s.sigma))?,
        };
        let protocol = || s.protocol(drive);
        let lattice = || -> Result<LatticeParams, ParamError> {
            let size = SystemSize::new(s.l.unwrap_or(defaults::L))?;
            Ok(LatticeParams::new(size, material, drive, dt, integrator)?
                .with_precision(s.precision.unwrap_or_default()))
        };
        let run = match s.model.expect("filled by normalized") {
            ModelKind::OneSite => {
                let potential = s.potential.unwrap_or(PotentialKind::Smooth);
                let params =
                    OneSiteParams::new(material, potential, drive, s.k.unwrap_or(defaults::K), dt, integrator)?;
                PointRun::OneSite { params, protocol: protocol()? }
            }
            ModelKind::Lattice => match scene {
                SceneKind::SlipOrientation => {
                    let windows = s.windows.unwrap_or(defaults::SLIP_WINDOWS);
                    if windows == 0 || windows > MAX_WINDOWS {
                        return Err(ParamError::new(
                            "windows",
                            format!("must be an integer in [1, {MAX_WINDOWS}], got {windows}"),
                        ));
                    }
                    PointRun::Slip { params: lattice()?, protocol: protocol()?, windows }
                }
                SceneKind::Annealed => {
                    let params = lattice()?;
                    let load_strain = span("load_strain", get(s.load_strain), false)?;
                    let map_window = span("map_window", get(s.map_window), false)?;
                    if map_window > 0.5 * load_strain {
                        return Err(ParamError::new(
                            "map_window",
                            format!("must be in (0, load_strain / 2 = {}], got {map_window}", 0.5 * load_strain),
                        ));
                    }
                    let diffusion = in_range("anneal_diffusion", get(s.anneal_diffusion), 0.0, MAX_DIFFUSION_DT / dt)?;
                    let mut prep = s.protocol(drive)?;
                    prep.transient = s.prep_strain.map(|x| span("prep_strain", x, true)).transpose()?.map(Span::Strain);
                    let protocol = AnnealProtocol {
                        prep,
                        anneal_time: span("anneal_time", get(s.anneal_time), true)?,
                        diffusion,
                        uniform: s.anneal_uniform.unwrap_or(true),
                        load_strain,
                        map_window,
                    };
                    PointRun::Annealed { params, protocol }
                }
                _ => PointRun::Lattice {
                    params: lattice()?,
                    protocol: protocol()?,
                    maps: s.maps.clone().unwrap_or_default(),
                },
            },
        };
        let point = Point { scene, seed: s.seed.unwrap_or_default(), series_points, run };
        let site_steps = point.site_steps();
        if site_steps > MAX_SITE_STEPS {
            let fixed = s.window_strain.is_some() || s.window_time.is_some() || s.model == Some(ModelKind::OneSite);
            let field = match (&point.run, drive, fixed) {
                (PointRun::Annealed { .. }, _, _) => "load_strain",
                (_, Drive::Strain { .. }, true) => "window_strain",
                (_, Drive::Stress { .. }, true) => "window_time",
                (_, Drive::Strain { .. }, false) => "max_strain",
                (_, Drive::Stress { .. }, false) => "max_time",
            };
            return Err(ParamError::new(
                field,
                format!("the point could take up to {site_steps:.2e} site-steps (more than {MAX_SITE_STEPS:.0e}); shorten the spans or max_strain, use fewer replicas, raise gd or shrink L"),
            ));
        }
        Ok(point)
    }

    /// The protocol of a normalized spec under `drive`: fixed spans where given, the budget,
    /// the least steady part, the targets and the replicas (one-site specs have fixed spans and
    /// nothing else).
    fn protocol(&self, drive: Drive) -> Result<Protocol, ParamError> {
        let opt_span = |name: &str, v: Option<f64>, allow_zero: bool| v.map(|x| span(name, x, allow_zero)).transpose();
        let (strain, names) = match drive {
            Drive::Strain { .. } => (true, ["transient_strain", "window_strain", "min_strain", "max_strain"]),
            Drive::Stress { .. } => (false, ["transient_time", "window_time", "min_time", "max_time"]),
        };
        let pick = |a: Option<f64>, b: Option<f64>| if strain { a } else { b };
        let to_span = |x: f64| if strain { Span::Strain(x) } else { Span::Time(x) };
        let transient = opt_span(names[0], pick(self.transient_strain, self.transient_time), true)?;
        let window = opt_span(names[1], pick(self.window_strain, self.window_time), false)?;
        if self.model == Some(ModelKind::OneSite) {
            let (Some(t), Some(w)) = (transient, window) else {
                unreachable!("normalized fills a one-site point's spans")
            };
            return Ok(Protocol::fixed(to_span(t), to_span(w)));
        }
        let first_run = span(names[2], pick(self.min_strain, self.min_time).expect("filled"), false)?;
        let budget = span(names[3], pick(self.max_strain, self.max_time).expect("filled"), false)?;
        if first_run > budget {
            return Err(ParamError::new(names[2], format!("must be at most {} = {budget}, got {first_run}", names[3])));
        }
        if let Some(t) = transient.filter(|&t| window.is_none() && t >= first_run) {
            return Err(ParamError::new(
                names[2],
                format!("must exceed {} = {t} (the first run includes the given transient), got {first_run}", names[0]),
            ));
        }
        let replicas = self.replicas.unwrap_or(1);
        if replicas == 0 || replicas > MAX_REPLICAS {
            return Err(ParamError::new(
                "replicas",
                format!("must be an integer in [1, {MAX_REPLICAS}], got {replicas}"),
            ));
        }
        let measured = if strain { "sigma" } else { "gd" };
        let mut targets = Vec::new();
        for (name, value) in self.target.iter().flatten() {
            let field = format!("target.{name}");
            let observable = TARGET_OBSERVABLES
                .into_iter()
                .find(|o| o == name && (*o == measured || !["sigma", "gd"].contains(o)))
                .ok_or_else(|| {
                    ParamError::new(
                        &field,
                        format!("not an observable with a target here; one of \"{measured}\", \"e1\", \"energy\""),
                    )
                })?;
            let tolerance = value.tolerance().map_err(|why| ParamError::new(&field, why))?;
            targets.push(Target { observable, tolerance });
        }
        Ok(Protocol {
            transient: transient.map(to_span),
            window: window.map(to_span),
            first_run: to_span(first_run),
            budget: to_span(budget),
            targets,
            replicas,
        })
    }
}

impl Point {
    /// Site-steps (sites x steps x force evaluations x replicas) the point may take: its cost
    /// at most, with a search for the steady state that runs to its budget.
    pub fn site_steps(&self) -> f64 {
        self.cost(|p| p.budget)
    }

    /// Site-steps the point takes at least: a search that ends after its first run.
    pub fn least_site_steps(&self) -> f64 {
        self.cost(|p| p.first_run)
    }

    /// Site-steps of one step of the point (sites x force evaluations x replicas; 0 for the
    /// quasi-static local friction): a finished point took its outcome's `steps` times this.
    pub fn site_steps_per_step(&self) -> f64 {
        let lattice = |params: &LatticeParams, replicas: u32| {
            (params.size.sites() as u64 * params.integrator.stages()) as f64 * f64::from(replicas)
        };
        match &self.run {
            PointRun::LocalYield { .. } => 0.0,
            PointRun::OneSite { params, .. } => params.integrator.stages() as f64,
            PointRun::Lattice { params, protocol, .. } | PointRun::Slip { params, protocol, .. } => {
                lattice(params, protocol.replicas)
            }
            PointRun::Annealed { params, .. } => lattice(params, 1),
        }
    }

    /// The precision a lattice point computes in; `None` for the one-site model and local friction.
    pub fn lattice_precision(&self) -> Option<Precision> {
        match &self.run {
            PointRun::OneSite { .. } | PointRun::LocalYield { .. } => None,
            PointRun::Lattice { params, .. } | PointRun::Slip { params, .. } | PointRun::Annealed { params, .. } => {
                Some(params.precision)
            }
        }
    }

    /// The cost when a search runs for `searched(protocol)`.
    fn cost(&self, searched: impl Fn(&Protocol) -> Span) -> f64 {
        let time = |sp: Span, drive: Drive| match (sp, drive) {
            (Span::Strain(x), Drive::Strain { gd }) => x / gd,
            (Span::Time(x), _) | (Span::Strain(x), Drive::Stress { .. }) => x,
        };
        // What a protocol runs: its fixed spans, and its search where it has one.
        let length = |p: &Protocol, drive: Drive, windows: f64| {
            let fixed = |sp: Option<Span>| sp.map_or(0.0, |sp| time(sp, drive));
            let search = time(searched(p), drive);
            match (p.transient, p.window) {
                (Some(_), Some(_)) => fixed(p.transient) + windows * fixed(p.window),
                (None, Some(_)) => search + windows * fixed(p.window),
                (_, None) => search.max(fixed(p.transient)),
            }
        };
        let (params, total_time, replicas) = match &self.run {
            PointRun::LocalYield { .. } => return 0.0,
            PointRun::OneSite { params, protocol } => {
                let stages = params.integrator.stages() as f64;
                return length(protocol, params.drive, 1.0) / params.dt.get() * stages;
            }
            PointRun::Lattice { params, protocol, .. } => {
                (params, length(protocol, params.drive, 1.0), protocol.replicas)
            }
            PointRun::Slip { params, protocol, windows } => {
                (params, length(protocol, params.drive, f64::from(*windows)), protocol.replicas)
            }
            PointRun::Annealed { params, protocol } => {
                let prep = length(&protocol.prep, params.drive, 0.0);
                let load = time(Span::Strain(protocol.load_strain), params.drive);
                (params, prep + protocol.anneal_time + load, 1)
            }
        };
        total_time / params.dt.get()
            * params.size.sites() as f64
            * params.integrator.stages() as f64
            * f64::from(replicas)
    }
}
