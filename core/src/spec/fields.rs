//! The point fields: [`PointSpec`] as a user writes it, the one table of its fields ([`FIELDS`]:
//! name, JSON type, range, unit, meaning) that normalization, the schema, the figure and the
//! submit form read, the limits the ranges are made of, and the defaults.

use std::collections::BTreeMap;

use crate::integrator::Integrator;
use crate::params::limits;
use crate::potential::PotentialKind;
use crate::preset::Preset;
use crate::real::Precision;
use crate::spec::kinds::{Control, Critical, MapKind, ModelKind, SceneKind};
use crate::spec::target::TargetValue;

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

/// Longest span (strain or time) of any phase.
pub const MAX_SPAN: f64 = 1e9;

/// A numeric range: `[min, max]`, either end open or unbounded; `max_rule` names a bound that
/// depends on other fields.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Range {
    pub min: Option<f64>,
    pub max: Option<f64>,
    pub min_open: bool,
    pub integer: bool,
    pub even: bool,
    pub max_rule: Option<&'static str>,
}

const fn closed(min: f64, max: f64) -> Range {
    Range { min: Some(min), max: Some(max), min_open: false, integer: false, even: false, max_rule: None }
}

const fn above_zero(max: f64) -> Range {
    Range { min_open: true, ..closed(0.0, max) }
}

const fn count(min: u32, max: u32) -> Range {
    Range { integer: true, ..closed(min as f64, max as f64) }
}

const SPAN: Range = above_zero(MAX_SPAN);
const SPAN_OR_ZERO: Range = closed(0.0, MAX_SPAN);

/// One point field: its JSON name and type, the values or range it allows, unit and meaning.
#[derive(Debug, Clone, Copy)]
pub struct Field {
    /// The JSON name.
    pub name: &'static str,
    /// The JSON type (`number`, `integer`, `string`, `boolean`, `array`, `object`).
    pub kind: &'static str,
    /// The names it takes, for a field that names a choice (or a list of them).
    pub values: Option<fn() -> Vec<&'static str>>,
    pub range: Option<Range>,
    pub unit: &'static str,
    pub meaning: &'static str,
    /// A value to try the field with where it has no default (to learn where it applies).
    pub example: Option<&'static str>,
    /// For a number a sweep varies and a figure may plot against: its axis label and its value.
    pub axis: Option<Axis>,
    /// Whether a spec gives the field.
    pub given: fn(&PointSpec) -> bool,
}

/// A numeric point parameter as an axis: its label, and its value in a spec.
#[derive(Debug, Clone, Copy)]
pub struct Axis {
    pub label: &'static str,
    pub value: fn(&PointSpec) -> Option<f64>,
}

impl Field {
    /// The field called `name`, if [`FIELDS`] has it.
    pub fn named(name: &str) -> Option<&'static Field> {
        FIELDS.iter().find(|f| f.name == name)
    }
}

const fn field(
    name: &'static str,
    kind: &'static str,
    range: Option<Range>,
    unit: &'static str,
    meaning: &'static str,
    given: fn(&PointSpec) -> bool,
) -> Field {
    Field { name, kind, values: None, range, unit, meaning, example: None, axis: None, given }
}

const fn choice(
    name: &'static str,
    values: fn() -> Vec<&'static str>,
    meaning: &'static str,
    given: fn(&PointSpec) -> bool,
) -> Field {
    Field { values: Some(values), ..field(name, "string", None, "", meaning, given) }
}

const fn tried(f: Field, example: &'static str) -> Field {
    Field { example: Some(example), ..f }
}

const fn axis(f: Field, label: &'static str, value: fn(&PointSpec) -> Option<f64>) -> Field {
    Field { axis: Some(Axis { label, value }), ..f }
}

/// Every field of [`PointSpec`], in the order the schema lists them (a server test checks that
/// this is what serde accepts, field for field).
pub const FIELDS: [Field; 37] = [
    choice(
        "scene",
        || SceneKind::ALL.map(SceneKind::name).to_vec(),
        "what the point runs and reports (MODEL.md §3)",
        |s| s.scene.is_some(),
    ),
    choice(
        "model",
        || ModelKind::ALL.map(ModelKind::name).to_vec(),
        "the one-site model or the L x L lattice",
        |s| s.model.is_some(),
    ),
    field("seed", "integer", None, "", "the random seed of the basins and the start", |s| s.seed.is_some()),
    choice(
        "preset",
        || Preset::ALL.map(Preset::name).to_vec(),
        "the speed/accuracy trade that fills dt, integrator, precision, budgets and targets",
        |s| s.preset.is_some(),
    ),
    axis(
        field(
            "alpha",
            "number",
            Some(closed(limits::ALPHA.0, limits::ALPHA.1)),
            "",
            "volume-shear coupling constant",
            |s| s.alpha.is_some(),
        ),
        "coupling α",
        // 0 is alpha's default in every scene.
        |s| Some(s.alpha.unwrap_or(0.0)),
    ),
    axis(
        field("B", "number", Some(closed(limits::B_MIN, limits::B_MAX)), "stress", "bulk modulus", |s| s.b.is_some()),
        "bulk modulus B",
        |s| s.b,
    ),
    axis(
        field("p", "number", Some(closed(limits::P.0, limits::P.1)), "stress", "imposed pressure", |s| s.p.is_some()),
        "pressure p",
        |s| s.p,
    ),
    choice(
        "control",
        || Control::ALL.map(Control::name).to_vec(),
        "strain control (gd imposed) or stress control (sigma imposed)",
        |s| s.control.is_some(),
    ),
    axis(
        field("gd", "number", Some(above_zero(limits::GD_MAX)), "1/time", "imposed shear rate", |s| s.gd.is_some()),
        "strain rate γ̇",
        |s| s.gd,
    ),
    axis(
        tried(
            field(
                "sigma",
                "number",
                Some(closed(limits::SIGMA.0, limits::SIGMA.1)),
                "stress",
                "imposed shear stress (stress control)",
                |s| s.sigma.is_some(),
            ),
            "1",
        ),
        "imposed stress σ",
        |s| s.sigma,
    ),
    axis(
        field(
            "k",
            "number",
            Some(above_zero(limits::K_MAX)),
            "stress",
            "stiffness of the spring that drives the one site",
            |s| s.k.is_some(),
        ),
        "drive stiffness k",
        |s| s.k,
    ),
    choice(
        "potential",
        || PotentialKind::ALL.map(PotentialKind::name).to_vec(),
        "the one site's shear potential",
        |s| s.potential.is_some(),
    ),
    axis(
        field(
            "L",
            "integer",
            Some(Range { integer: true, even: true, ..closed(limits::L.0 as f64, limits::L.1 as f64) }),
            "sites",
            "linear size of the periodic L x L lattice",
            |s| s.l.is_some(),
        ),
        "system size L",
        |s| s.l.map(|l| l as f64),
    ),
    axis(
        field(
            "dt",
            "number",
            Some(Range {
                max_rule: Some("the explicit stability bound 2/lambda_max of B and alpha"),
                ..above_zero(f64::INFINITY)
            }),
            "time",
            "time step",
            |s| s.dt.is_some(),
        ),
        "time step dt",
        |s| s.dt,
    ),
    choice(
        "integrator",
        || Integrator::ALL.map(Integrator::name).to_vec(),
        "explicit Euler (one force evaluation a step) or Heun (two, second order)",
        |s| s.integrator.is_some(),
    ),
    choice(
        "precision",
        || Precision::ALL.map(Precision::name).to_vec(),
        "precision of forces, rates and FFTs (the state is always f64)",
        |s| s.precision.is_some(),
    ),
    field(
        "transient_strain",
        "number",
        Some(SPAN_OR_ZERO),
        "strain",
        "discarded start (detected when not given, lattice)",
        |s| s.transient_strain.is_some(),
    ),
    field(
        "window_strain",
        "number",
        Some(SPAN),
        "strain",
        "averaging window (open-ended until the targets are met when not given, lattice)",
        |s| s.window_strain.is_some(),
    ),
    field("transient_time", "number", Some(SPAN_OR_ZERO), "time", "discarded start under stress control", |s| {
        s.transient_time.is_some()
    }),
    field("window_time", "number", Some(SPAN), "time", "averaging window under stress control", |s| {
        s.window_time.is_some()
    }),
    field(
        "replicas",
        "integer",
        Some(count(1, MAX_REPLICAS)),
        "",
        "independent replicas averaged into one result",
        |s| s.replicas.is_some(),
    ),
    field("max_strain", "number", Some(SPAN), "strain", "the most strain a replica runs", |s| s.max_strain.is_some()),
    field("max_time", "number", Some(SPAN), "time", "the most time a replica runs (stress control)", |s| {
        s.max_time.is_some()
    }),
    field(
        "min_strain",
        "number",
        Some(Range { max_rule: Some("max_strain"), ..SPAN }),
        "strain",
        "strain of a replica's first run (doubled while the checks fail)",
        |s| s.min_strain.is_some(),
    ),
    field(
        "min_time",
        "number",
        Some(Range { max_rule: Some("max_time"), ..SPAN }),
        "time",
        "time of a replica's first run (stress control)",
        |s| s.min_time.is_some(),
    ),
    field(
        "target",
        "object",
        None,
        "",
        "standard error wanted per observable: absolute (1e-4) or relative (\"0.5%\")",
        |s| s.target.is_some(),
    ),
    tried(
        field(
            "series_points",
            "integer",
            Some(count(0, MAX_SERIES_POINTS)),
            "rows",
            "rows of the decimated time series (0 for none)",
            |s| s.series_points.is_some(),
        ),
        "100",
    ),
    Field {
        kind: "array",
        ..choice(
            "maps",
            || MapKind::ALL.map(MapKind::name).to_vec(),
            "maps to return: accumulated_e2, e1, activity",
            |s| s.maps.is_some(),
        )
    },
    field(
        "windows",
        "integer",
        Some(count(1, MAX_WINDOWS)),
        "",
        "number of consecutive slip windows of window_strain",
        |s| s.windows.is_some(),
    ),
    tried(
        field(
            "prep_strain",
            "number",
            Some(SPAN_OR_ZERO),
            "strain",
            "strain of the steady state prepared before annealing (detected when not given)",
            |s| s.prep_strain.is_some(),
        ),
        "1",
    ),
    field("anneal_time", "number", Some(SPAN_OR_ZERO), "time", "duration of the annealing at gd = 0", |s| {
        s.anneal_time.is_some()
    }),
    field(
        "anneal_diffusion",
        "number",
        Some(Range { max_rule: Some("0.2 / dt"), ..closed(0.0, f64::INFINITY) }),
        "1/time",
        "diffusion constant D of de0/dt = D lap e0",
        |s| s.anneal_diffusion.is_some(),
    ),
    field("anneal_uniform", "boolean", None, "", "finish at the uniform-e0 limit (e0 set to its mean)", |s| {
        s.anneal_uniform.is_some()
    }),
    field("load_strain", "number", Some(SPAN), "strain", "strain applied at gd after annealing", |s| {
        s.load_strain.is_some()
    }),
    field(
        "map_window",
        "number",
        Some(Range { max_rule: Some("load_strain / 2"), ..SPAN }),
        "strain",
        "strain width of the map windows A, B, C",
        |s| s.map_window.is_some(),
    ),
    choice(
        "critical",
        || Critical::ALL.map(Critical::name).to_vec(),
        "local_friction: quasi-static yield stress or flow stress at a slow rate",
        |s| s.critical.is_some(),
    ),
    tried(
        field(
            "start_from",
            "string",
            None,
            "",
            "the point whose end state this one starts from (set by continue_along)",
            |s| s.start_from.is_some(),
        ),
        "\"point 0000000000000000\"",
    ),
];
