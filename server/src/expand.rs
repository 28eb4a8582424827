//! Sweep specs: parsed from JSON into a [`SweepSpec`], validated whole, and expanded into points.
//!
//! A sweep is `{"name", "scene", "base", "axes", "seeds", "keep_state", "continue_along"}`; each
//! point is `base` ⊕ one combination of the axes ⊕ a seed ⊕ the scene. With `continue_along`
//! naming an axis, the points along it run as chains, one per combination of the other axes and
//! seed: each starts from the end state of the one before (`start_from`), in the axis's order,
//! except `gd`, which runs from the fastest rate down. Every point is parsed once by the core
//! into a [`NormalizedPoint`] (normalized and validated), which the plan, the cost and the store
//! take as it is, so the server holds no parameter ranges of its own; an error names the path of the offending input (`base.alpha`,
//! `axes.gd[2]`, `axes.gd.logspace`, `seeds`, `scene`).
//!
//! A goal sweep (`"goal"` and `"budget"`, issue 32) gives `gd` a range, `{"range": [lo, hi],
//! "scale": "log"}`, from which the planner (`science::planner`) chooses the rates round by
//! round: [`expand`] checks it whole and expands no point; [`GoalSweep::point`] makes each
//! point the planner asks for, through the same expansion as any sweep's.

use std::collections::BTreeMap;
use std::fmt;

use serde::de::{self, Deserializer, MapAccess, SeqAccess, Visitor};
use serde::Deserialize;
use serde_json::{Map, Value};
use yieldsweep_core::params::ParamError;
use yieldsweep_core::spec::{ModelKind, NormalizedPoint, PointSpec, SceneKind, TargetValue};

use crate::science::planner::{self, Range, Scale};

mod goal;
pub use goal::GoalSweep;

/// A sweep spec as submitted. Each point field keeps its JSON name (`B`, `L`) in the paths of
/// errors.
#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SweepSpec {
    #[serde(default)]
    pub name: String,
    /// The scene of every point (set once, here).
    pub scene: Option<SceneKind>,
    /// The fields every point shares.
    #[serde(default, deserialize_with = "point_fields")]
    pub base: PointSpec,
    /// Point fields that vary, in the order of their names (the last varies fastest).
    #[serde(default)]
    pub axes: BTreeMap<String, AxisSpec>,
    pub seeds: Option<Seeds>,
    /// Keep each point's final state (its fields), for `/api/points/{id}/state.npz`.
    #[serde(default)]
    pub keep_state: bool,
    /// The axis whose points run as chains, each from the end state of the one before.
    pub continue_along: Option<String>,
    /// A sweep-level result and the error it must reach (`{"herschel_bulkley.sigma_c": "0.5%"}`):
    /// the planner then chooses the points.
    pub goal: Option<BTreeMap<String, TargetValue>>,
    /// What a goal sweep may spend.
    pub budget: Option<Budget>,
}

/// The fields of a sweep spec, for errors and the schema.
pub const SWEEP_FIELDS: [&str; 9] =
    ["name", "scene", "base", "axes", "seeds", "keep_state", "continue_along", "goal", "budget"];

/// What a goal sweep may spend.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Budget {
    /// Core-hours of the sweep's points, at the cost rates this server measures.
    pub core_hours: f64,
}

/// The most core-hours a budget may be (a year of a core).
pub const MAX_BUDGET_CORE_HOURS: f64 = 8760.0;

/// The values an axis takes: a list of a point field's values, or generated.
#[derive(Debug, Clone, PartialEq)]
pub enum AxisSpec {
    List(Vec<Value>),
    /// `{"linspace": [start, stop, count]}`: `count` evenly spaced values, both ends included.
    Linspace(f64, f64, u64),
    /// `{"logspace": [start_exp, stop_exp, count]}`: `10^x` of a linspace of exponents.
    Logspace(f64, f64, u64),
    /// `{"range": [lo, hi], "scale": "log" | "linear"}`: the values a goal sweep's planner
    /// chooses from (the scale, when not given, is the goal's: log for `gd`, else linear).
    Range(f64, f64, Option<Scale>),
}

/// The seeds of every combination: `N` for seeds `1..=N`, or a list.
#[derive(Debug, Clone, PartialEq)]
pub enum Seeds {
    Count(u64),
    List(Vec<u64>),
}

const AXIS_ALLOWED: &str = "a non-empty list of values, {\"linspace\": [start, stop, count]}, \
     {\"logspace\": [start_exp, stop_exp, count]} or, with a goal, {\"range\": [lo, hi], \"scale\": \"log\"}";

impl<'de> Deserialize<'de> for AxisSpec {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct AxisVisitor;
        impl<'de> Visitor<'de> for AxisVisitor {
            type Value = AxisSpec;
            fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
                f.write_str(AXIS_ALLOWED)
            }
            fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<AxisSpec, A::Error> {
                let mut values = Vec::new();
                while let Some(v) = seq.next_element()? {
                    values.push(v);
                }
                Ok(AxisSpec::List(values))
            }
            fn visit_map<A: MapAccess<'de>>(self, mut map: A) -> Result<AxisSpec, A::Error> {
                let (mut axis, mut range, mut scale) = (None, None, None);
                while let Some(key) = map.next_key::<String>()? {
                    match key.as_str() {
                        _ if axis.is_some() => return Err(de::Error::invalid_length(2, &self)),
                        "linspace" => axis = Some(map.next_value().map(|(a, b, n)| AxisSpec::Linspace(a, b, n))?),
                        "logspace" => axis = Some(map.next_value().map(|(a, b, n)| AxisSpec::Logspace(a, b, n))?),
                        "range" if range.is_none() => range = Some(map.next_value::<(f64, f64)>()?),
                        "scale" if scale.is_none() => scale = Some(map.next_value::<ScaleName>()?),
                        _ => {
                            return Err(de::Error::unknown_variant(&key, &["linspace", "logspace", "range", "scale"]));
                        }
                    }
                    if axis.is_some() && (range.is_some() || scale.is_some()) {
                        return Err(de::Error::invalid_length(2, &self));
                    }
                }
                match (axis, range, scale) {
                    (Some(axis), None, None) => Ok(axis),
                    (None, Some((lo, hi)), scale) => Ok(AxisSpec::Range(lo, hi, scale.map(|ScaleName(s)| s))),
                    (None, None, Some(_)) => Err(de::Error::missing_field("range")),
                    _ => Err(de::Error::invalid_length(0, &self)),
                }
            }
        }
        d.deserialize_any(AxisVisitor)
    }
}

/// A range's `"scale"`.
struct ScaleName(Scale);

impl<'de> Deserialize<'de> for ScaleName {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        match String::deserialize(d)?.as_str() {
            "log" => Ok(ScaleName(Scale::Log)),
            "linear" => Ok(ScaleName(Scale::Linear)),
            other => Err(de::Error::unknown_variant(other, &["log", "linear"])),
        }
    }
}

impl<'de> Deserialize<'de> for Seeds {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct SeedsVisitor;
        impl<'de> Visitor<'de> for SeedsVisitor {
            type Value = Seeds;
            fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
                f.write_str("an integer N (seeds 1..=N) or a non-empty list of distinct unsigned integers")
            }
            fn visit_u64<E: de::Error>(self, n: u64) -> Result<Seeds, E> {
                Ok(Seeds::Count(n))
            }
            fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<Seeds, A::Error> {
                let mut seeds = Vec::new();
                while let Some(s) = seq.next_element()? {
                    seeds.push(s);
                }
                Ok(Seeds::List(seeds))
            }
        }
        d.deserialize_any(SeedsVisitor)
    }
}

/// Point fields from an object only (serde's derive would read a struct from a list too).
fn point_fields<'de, D: Deserializer<'de>>(d: D) -> Result<PointSpec, D::Error> {
    struct Fields;
    impl<'de> Visitor<'de> for Fields {
        type Value = PointSpec;
        fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
            f.write_str("an object of point fields (see GET /api/schema)")
        }
        fn visit_map<A: MapAccess<'de>>(self, map: A) -> Result<PointSpec, A::Error> {
            PointSpec::deserialize(de::value::MapAccessDeserializer::new(map))
        }
    }
    d.deserialize_map(Fields)
}

/// Parses a sweep spec, naming the path of the first bad field.
pub fn parse_sweep(spec: &Value) -> Result<SweepSpec, SpecError> {
    serde_path_to_error::deserialize(spec).map_err(|e| {
        let reason = e.inner().to_string();
        let field = e.path().to_string().trim_start_matches('.').to_string();
        let allowed = reason.split_once("expected ").map_or_else(|| reason.clone(), |(_, a)| a.to_string());
        SpecError::new(field, reason).allowed(allowed)
    })
}

/// Why a sweep spec was refused: the path of the bad input, what is wrong, what is allowed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{field}: {reason}")]
pub struct SpecError {
    pub field: String,
    pub reason: String,
    pub allowed: Option<String>,
    /// The request is malformed, not its spec: a body that is not JSON at all, a query
    /// parameter the route does not take (400 rather than 422).
    pub malformed: bool,
}

impl SpecError {
    pub(crate) fn new(field: impl Into<String>, reason: impl Into<String>) -> Self {
        SpecError { field: field.into(), reason: reason.into(), allowed: None, malformed: false }
    }

    /// A bad query parameter.
    pub fn query(field: &str, reason: impl Into<String>, allowed: &str) -> Self {
        SpecError::new(field, reason).allowed(allowed)
    }

    /// A query parameter the route does not take: the request is malformed, not its spec (400).
    pub fn malformed(field: &str, reason: impl Into<String>, allowed: &str) -> Self {
        SpecError { malformed: true, ..SpecError::query(field, reason, allowed) }
    }

    pub(crate) fn allowed(mut self, allowed: impl Into<String>) -> Self {
        self.allowed = Some(allowed.into());
        self
    }
}

/// One point of a sweep, ready to store.
#[derive(Debug, Clone, PartialEq)]
pub struct PlannedPoint {
    /// The normalized spec (every default filled in) and the point it validates into.
    pub spec: NormalizedPoint,
    /// Canonical JSON of `spec`: sorted keys, no whitespace.
    pub canonical: String,
    /// sha256 of the canonical JSON and the solver version, hex.
    pub key: String,
    pub seed: u64,
    /// The point of the sweep (its index) whose end state this one starts from, in a chain.
    pub after: Option<usize>,
}

/// A validated, expanded sweep.
#[derive(Debug, Clone, PartialEq)]
pub struct Sweep {
    pub name: String,
    pub points: Vec<PlannedPoint>,
    /// Combinations that gave a point already in the sweep (counted once), the seeds of a point
    /// that draws no random numbers among them.
    pub duplicates: usize,
    /// What the expansion did that the spec did not say (seeds collapsed), for the reply.
    pub warnings: Vec<String>,
    /// Keep each point's final state (its fields), for `/api/points/{id}/state.npz`.
    pub keep_state: bool,
    /// For a goal sweep (whose `points` are empty: the planner chooses them), what it needs.
    pub goal: Option<GoalSweep>,
}

/// One axis: its values, and how to name one of them in an error.
struct Axis {
    field: String,
    values: Vec<Value>,
    /// `Some("linspace")` when generated, so errors point at the generator.
    generator: Option<&'static str>,
}

impl Axis {
    fn path(&self, index: usize) -> String {
        match self.generator {
            Some(g) => format!("axes.{}.{g}", self.field),
            None => format!("axes.{}[{index}]", self.field),
        }
    }
}

/// Parses a request body into JSON, naming the field nearest a syntax error (so a Python
/// `NaN` or a stray quote is reported beside the key it follows).
pub fn parse_body(body: &[u8]) -> Result<Value, SpecError> {
    serde_json::from_slice(body).map_err(|e| {
        // The error's position counts bytes of the body, which need not be UTF-8: cut the bytes
        // there, then read them (a lossy string would shift every offset after a bad byte).
        let offset = byte_offset(body, e.line(), e.column());
        let field = last_key_before(&String::from_utf8_lossy(&body[..offset])).unwrap_or_default();
        SpecError { malformed: true, ..SpecError::new(field, format!("not valid JSON: {e}")) }
            .allowed("JSON numbers are finite; strings are quoted")
    })
}

fn byte_offset(body: &[u8], line: usize, column: usize) -> usize {
    let start: usize = body.split_inclusive(|&b| b == b'\n').take(line.saturating_sub(1)).map(<[u8]>::len).sum();
    (start + column).min(body.len())
}

/// The last `"key":` in `text`.
fn last_key_before(text: &str) -> Option<String> {
    let colon = text.rfind(':')?;
    let head = text[..colon].trim_end().strip_suffix('"')?;
    let open = head.rfind('"')?;
    Some(head[open + 1..].to_string())
}

/// Parses `{field: value}` as a point spec, to check one value's type and name in isolation.
fn probe(field: &str, value: &Value, path: &str) -> Result<(), SpecError> {
    let mut one = Map::new();
    one.insert(field.to_string(), value.clone());
    serde_json::from_value::<PointSpec>(Value::Object(one)).map(|_| ()).map_err(|e| {
        let reason = e.to_string();
        let allowed = reason.split_once("expected ").map_or_else(|| reason.clone(), |(_, a)| a.to_string());
        SpecError::new(path, reason).allowed(allowed)
    })
}

fn count_arg(field: &str, n: u64, max: usize) -> Result<usize, SpecError> {
    match usize::try_from(n) {
        Ok(n) if n >= 1 && n <= max => Ok(n),
        _ => Err(SpecError::new(field, format!("must be an integer in [1, {max}], got {n}"))
            .allowed(format!("an integer in [1, {max}]"))),
    }
}

fn axis(field: &str, spec: &AxisSpec, max_points: usize) -> Result<Axis, SpecError> {
    let path = format!("axes.{field}");
    if field == "seed" {
        return Err(SpecError::new(path, "seeds are not an axis").allowed("\"seeds\": N or [s1, s2, ...]"));
    }
    if field == "scene" {
        return Err(SpecError::new(path, "the scene is set once, at the top level").allowed("top-level \"scene\""));
    }
    if field == "start_from" {
        return Err(SpecError::new(path, "set for each point of a chain by the server")
            .allowed("\"continue_along\": an axis, to run its points as chains"));
    }
    let axis = match *spec {
        AxisSpec::List(ref values) if values.is_empty() => {
            return Err(SpecError::new(path, "empty axis").allowed(AXIS_ALLOWED));
        }
        AxisSpec::List(ref values) => Axis { field: field.to_string(), values: values.clone(), generator: None },
        AxisSpec::Range(..) => {
            return Err(SpecError::new(
                format!("{path}.range"),
                "a range is for a goal sweep's planner to choose from",
            )
            .allowed("a \"goal\" and a \"budget\" on the sweep, or a list, linspace or logspace"));
        }
        AxisSpec::Linspace(a, b, n) | AxisSpec::Logspace(a, b, n) => {
            let generator = if matches!(spec, AxisSpec::Linspace(..)) { "linspace" } else { "logspace" };
            let gpath = format!("{path}.{generator}");
            let n = count_arg(&gpath, n, max_points)?;
            let values = (0..n)
                .map(|i| {
                    let x = if n == 1 {
                        a
                    } else if i == n - 1 {
                        b
                    } else {
                        a + (b - a) * i as f64 / (n - 1) as f64
                    };
                    if generator == "logspace" {
                        10f64.powf(x)
                    } else {
                        x
                    }
                })
                .map(json_number)
                .collect::<Result<Vec<_>, _>>()
                .map_err(|x| {
                    SpecError::new(&gpath, format!("generates {x}, not a finite number")).allowed(AXIS_ALLOWED)
                })?;
            Axis { field: field.to_string(), values, generator: Some(generator) }
        }
    };
    for (i, v) in axis.values.iter().enumerate() {
        probe(field, v, &axis.path(i))?;
    }
    Ok(axis)
}

/// A generated value as JSON: integral values as integers, so they also fit integer fields (`L`).
fn json_number(x: f64) -> Result<Value, f64> {
    if x.fract() == 0.0 && x.abs() < 9.0e15 {
        Ok(Value::from(x as i64))
    } else {
        serde_json::Number::from_f64(x).map(Value::Number).ok_or(x)
    }
}

fn seeds(seeds: &Seeds, max_points: usize) -> Result<Vec<u64>, SpecError> {
    let allowed =
        format!("an integer N in [1, {max_points}] (seeds 1..=N) or a non-empty list of distinct unsigned integers");
    match seeds {
        Seeds::Count(n) => Ok((1..=count_arg("seeds", *n, max_points)? as u64).collect()),
        Seeds::List(list) if list.is_empty() => {
            Err(SpecError::new("seeds", "expected seeds, got an empty list").allowed(allowed))
        }
        Seeds::List(list) => {
            if let Some(i) = (1..list.len()).find(|&i| list[..i].contains(&list[i])) {
                return Err(
                    SpecError::new(format!("seeds[{i}]"), format!("seed {} repeated", list[i])).allowed(allowed)
                );
            }
            Ok(list.clone())
        }
    }
}

/// A normalized, validated point, ready to store.
pub fn plan(spec: NormalizedPoint) -> PlannedPoint {
    let (canonical, key) = yieldsweep_protocol::key::of(&spec);
    let seed = spec.seed.unwrap_or_default();
    PlannedPoint { spec, canonical, key, seed, after: None }
}

/// Validates a whole sweep spec and expands it into its points (at most `max_points`).
pub fn expand(spec: &Value, max_points: usize) -> Result<Sweep, SpecError> {
    let parsed = parse_sweep(spec)?;
    if parsed.base.start_from.is_some() {
        return Err(SpecError::new("base.start_from", "set for each point of a chain by the server")
            .allowed("\"continue_along\": an axis, to run its points as chains"));
    }
    if parsed.goal.is_some() || parsed.budget.is_some() {
        let goal = GoalSweep::of(spec, &parsed)?;
        return Ok(Sweep {
            name: parsed.name,
            points: Vec::new(),
            duplicates: 0,
            warnings: Vec::new(),
            keep_state: parsed.keep_state,
            goal: Some(goal),
        });
    }
    expand_parsed(parsed, max_points)
}

fn expand_parsed(spec: SweepSpec, max_points: usize) -> Result<Sweep, SpecError> {
    if spec.name.contains('\0') {
        return Err(
            SpecError::new("name", "a name may not contain NUL (U+0000)").allowed("text without NUL characters")
        );
    }
    let base = &spec.base;
    if base.scene.is_some() {
        return Err(
            SpecError::new("base.scene", "the scene is set once, at the top level").allowed("top-level \"scene\"")
        );
    }
    // The base as the fields it sets, for the axes to add theirs to.
    let Value::Object(mut base) = serde_json::to_value(base).expect("a point spec serialises") else {
        unreachable!("a point spec serialises as an object")
    };
    base.retain(|_, v| !v.is_null());
    let mut axes = Vec::with_capacity(spec.axes.len());
    for (k, v) in &spec.axes {
        if base.contains_key(k) {
            return Err(SpecError::new(format!("axes.{k}"), format!("also set in base.{k}"))
                .allowed("each field in base or in axes, not both"));
        }
        axes.push(axis(k, v, max_points)?);
    }
    let seeds = match &spec.seeds {
        None => None,
        Some(_) if base.contains_key("seed") => {
            return Err(SpecError::new("seeds", "conflicts with base.seed").allowed("seeds or base.seed, not both"));
        }
        Some(s) => Some(seeds(s, max_points)?),
    };
    let chain = match &spec.continue_along {
        None => None,
        Some(f) => {
            let names: Vec<&str> = axes.iter().map(|a| a.field.as_str()).collect();
            let allowed = format!("the name of an axis of the sweep (one of: {})", names.join(", "));
            match axes.iter().position(|a| &a.field == f) {
                Some(c) => Some(c),
                None => return Err(SpecError::new("continue_along", format!("{f:?} is not an axis")).allowed(allowed)),
            }
        }
    };
    // The values of a chain's axis in the order the chain visits them (one pass without a chain).
    let links: Vec<usize> = match chain {
        Some(c) => chain_order(&axes[c]),
        None => vec![0],
    };
    let seed_count = seeds.as_ref().map_or(1, Vec::len);
    let total = axes.iter().try_fold(seed_count, |n, a| n.checked_mul(a.values.len()));
    match total {
        Some(n) if n <= max_points => {}
        _ => {
            let shown = total.map_or_else(|| "more than 2^64".to_string(), |n| n.to_string());
            let field = if seeds.is_some() && axes.iter().all(|a| a.values.len() == 1) { "seeds" } else { "axes" };
            return Err(SpecError::new(field, format!("the sweep expands to {shown} points"))
                .allowed(format!("at most {max_points} points per sweep")));
        }
    }
    let total = total.expect("checked");
    let scene = spec.scene.map(|s| Value::from(s.name()));
    let mut points: Vec<PlannedPoint> = Vec::with_capacity(total);
    let mut keys = std::collections::HashMap::with_capacity(total);
    let mut duplicates = 0;
    // Points of seeds after the first that draw no random numbers.
    let mut seedless = 0;
    let mut index = vec![0usize; axes.len()];
    for _ in 0..total / seed_count / links.len() {
        for s in 0..seed_count {
            // The point before in the chain: its identity and its index in `points`.
            let mut before: Option<(String, usize)> = None;
            for &link in &links {
                if let Some(c) = chain {
                    index[c] = link;
                }
                let mut obj = base.clone();
                for (axis, &i) in axes.iter().zip(&index) {
                    obj.insert(axis.field.clone(), axis.values[i].clone());
                }
                if let Some(seeds) = &seeds {
                    obj.insert("seed".into(), Value::from(seeds[s]));
                }
                if let Some(scene) = &scene {
                    obj.insert("scene".into(), scene.clone());
                }
                if let Some((identity, _)) = &before {
                    obj.insert("start_from".into(), Value::from(identity.as_str()));
                }
                let where_ = |e: ParamError| locate(e, &axes, &index, seeds.is_some());
                let normalize = |obj: serde_json::Map<String, Value>| {
                    let point: PointSpec = serde_json::from_value(Value::Object(obj)).map_err(|e| {
                        SpecError::new("base", e.to_string()).allowed("point fields (see GET /api/schema)")
                    })?;
                    point.point().map_err(where_)
                };
                let mut normalized = normalize(obj.clone())?;
                // The seeds of a point that draws no random numbers give the same bits: they are
                // one point, the first seed's.
                if let Some(seeds) = seeds.as_ref().filter(|_| s > 0 && !normalized.draws_random_numbers()) {
                    obj.insert("seed".into(), Value::from(seeds[0]));
                    normalized = normalize(obj)?;
                    seedless += 1;
                }
                if chain.is_some() && before.is_none() {
                    // The chain's first point must be able to hand on its end state.
                    let (scene, model) = (normalized.scene.unwrap_or_default(), normalized.model.expect("normalized"));
                    yieldsweep_core::spec::can_chain(scene, model).map_err(where_)?;
                }
                let identity = yieldsweep_core::snapshot::identity_of(&normalized);
                let mut planned = plan(normalized);
                planned.after = before.as_ref().map(|(_, at)| *at);
                let at = match keys.get(&planned.key) {
                    Some(&at) => {
                        duplicates += 1;
                        at
                    }
                    None => {
                        keys.insert(planned.key.clone(), points.len());
                        points.push(planned);
                        points.len() - 1
                    }
                };
                before = chain.map(|_| (identity, at));
            }
        }
        // Advance the odometer, last axis fastest (a chain's axis runs inside).
        for (d, axis) in axes.iter().enumerate().rev() {
            if Some(d) == chain {
                continue;
            }
            index[d] += 1;
            if index[d] < axis.values.len() {
                break;
            }
            index[d] = 0;
        }
    }
    let warnings = match (&seeds, seedless) {
        (Some(seeds), n) if n > 0 => vec![format!(
            "seeds: these points draw no random numbers (the one-site model with the smooth or cuspy potential, \
             or quasi-static local friction), so seeds {} \
             give the same bits as seed {}: {n} such points collapsed into those of seed {}",
            seeds[1..].iter().map(u64::to_string).collect::<Vec<_>>().join(", "),
            seeds[0],
            seeds[0]
        )],
        _ => Vec::new(),
    };
    Ok(Sweep { name: spec.name, points, duplicates, warnings, keep_state: spec.keep_state, goal: None })
}

/// The order a chain visits the values of its axis: `gd` from the fastest rate down (as a
/// rheometer's down-sweep), any other axis as listed.
fn chain_order(axis: &Axis) -> Vec<usize> {
    let mut order: Vec<usize> = (0..axis.values.len()).collect();
    if axis.field == "gd" {
        let rate = |i: usize| axis.values[i].as_f64().unwrap_or(f64::NAN);
        order.sort_by(|&a, &b| rate(b).total_cmp(&rate(a)));
    }
    order
}

/// Names the input a core validation error came from.
fn locate(e: ParamError, axes: &[Axis], index: &[usize], has_seeds: bool) -> SpecError {
    let field = match axes.iter().zip(index).find(|(a, _)| a.field == e.field) {
        Some((axis, &i)) if axis.generator.is_some() => {
            return SpecError::new(axis.path(i), format!("value {} (index {i}): {}", axis.values[i], e.reason))
                .allowed(e.reason);
        }
        Some((axis, &i)) => axis.path(i),
        None if e.field == "seed" && has_seeds => "seeds".to_string(),
        None if e.field == "scene" => "scene".to_string(),
        None if e.field == "start_from" => "continue_along".to_string(),
        None => format!("base.{}", e.field),
    };
    SpecError::new(field, e.reason.clone()).allowed(e.reason)
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;

    /// One-site points whose seed matters (the stochastic potential).
    fn one_site() -> Value {
        json!({ "model": "one_site", "potential": "stochastic", "window_strain": 20, "transient_strain": 5 })
    }

    #[test]
    fn grid_times_seeds_in_order() {
        let spec = json!({
            "base": one_site(),
            "axes": { "alpha": [0, 0.5], "gd": { "logspace": [-2, 0, 3] } },
            "seeds": 2
        });
        let sweep = expand(&spec, 100).unwrap();
        assert_eq!(sweep.points.len(), 12);
        let first = &sweep.points[0].spec;
        assert_eq!((first.alpha, first.gd, first.seed), (Some(0.0), Some(0.01), Some(1)));
        let last = &sweep.points[11].spec;
        assert_eq!((last.alpha, last.gd, last.seed), (Some(0.5), Some(1.0), Some(2)));
    }

    #[test]
    fn linspace_hits_both_ends_and_fits_integer_fields() {
        let spec = json!({ "base": { "model": "lattice", "window_strain": 0.1 }, "axes": { "L": { "linspace": [8, 16, 3] } } });
        let ls: Vec<_> = expand(&spec, 100).unwrap().points.iter().map(|p| p.spec.l).collect();
        assert_eq!(ls, [Some(8), Some(12), Some(16)]);
    }

    #[test]
    fn key_ignores_spelling_of_defaults() {
        let a = expand(&json!({ "base": { "model": "one_site" } }), 1).unwrap();
        let b = expand(&json!({ "base": { "model": "one_site", "alpha": 0, "dt": 0.01, "seed": 1 } }), 1).unwrap();
        assert_eq!(a.points[0].key, b.points[0].key);
        let c = expand(&json!({ "base": { "model": "one_site", "alpha": 0.1 } }), 1).unwrap();
        assert_ne!(a.points[0].key, c.points[0].key);
    }

    #[test]
    fn errors_name_the_input() {
        let field = |spec: Value| expand(&spec, 1000).unwrap_err().field;
        assert_eq!(field(json!({ "base": { "model": "one_site", "alpha": 9 } })), "base.alpha");
        assert_eq!(field(json!({ "base": one_site(), "axes": { "alpha": [0, 1, 7] } })), "axes.alpha[2]");
        assert_eq!(
            field(json!({ "base": one_site(), "axes": { "gd": { "logspace": [0, 3, 4] } } })),
            "axes.gd.logspace"
        );
        assert_eq!(field(json!({ "base": one_site(), "seeds": [1, "x"] })), "seeds[1]");
        assert_eq!(field(json!({ "base": one_site(), "scene": "flow" })), "scene");
    }

    #[test]
    fn duplicates_collapse() {
        let sweep = expand(&json!({ "base": one_site(), "axes": { "alpha": [0.1, 0.1, 0.2] } }), 10).unwrap();
        assert_eq!((sweep.points.len(), sweep.duplicates), (2, 1));
    }

    #[test]
    fn syntax_errors_name_the_nearest_key() {
        let e = parse_body(br#"{"base": {"model": "one_site", "alpha": NaN}}"#).unwrap_err();
        assert_eq!(e.field, "alpha");
        assert!(e.malformed);
    }

    /// Found by `tests/service/fuzz.rs`: a leading 0x80 byte panicked the handler, because the
    /// error's byte offset was used to slice the lossy (longer) UTF-8 text.
    #[test]
    fn bodies_that_are_not_utf8_are_refused_not_a_panic() {
        for body in [&b"\x80{}"[..], b"{\"alpha\": \xff}", "{\"é\": \u{fffd}".as_bytes(), b"{\"a\":\n\xc3"] {
            let e = parse_body(body).unwrap_err();
            assert!(e.malformed, "{body:?}");
        }
        assert_eq!(parse_body(b"{\"alpha\": \xff}").unwrap_err().field, "alpha");
    }

    #[test]
    fn every_example_sweep_is_accepted() {
        let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../examples/sweeps");
        let mut seen = 0;
        for entry in std::fs::read_dir(dir).unwrap() {
            let path = entry.unwrap().path();
            let spec: Value = serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap();
            let sweep = expand(&spec, 10_000).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
            assert!(!sweep.points.is_empty());
            seen += 1;
        }
        assert!(seen > 0);
    }
}

#[cfg(test)]
mod key_fixture {
    //! Point keys may never change: every point of every example, its canonical JSON and key as
    //! computed before the spec was typed (`example_points.json`), reproduced exactly.

    use super::*;
    use std::path::{Path, PathBuf};

    fn examples() -> Vec<PathBuf> {
        let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
        let mut files: Vec<PathBuf> = ["examples", "examples/sweeps"]
            .iter()
            .flat_map(|dir| std::fs::read_dir(root.join(dir)).unwrap())
            .map(|e| e.unwrap().path())
            .filter(|p| p.extension().is_some_and(|x| x == "json"))
            .collect();
        files.sort();
        files
    }

    /// `{file: [{canonical, key}]}` for every example: a sweep's points in order, a point spec's one.
    fn example_points() -> Value {
        let mut out = Map::new();
        for path in examples() {
            let spec: Value = serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap();
            let points: Vec<PlannedPoint> = if path.parent().unwrap().ends_with("sweeps") {
                expand(&spec, 100_000).unwrap().points
            } else {
                let point: PointSpec = serde_json::from_value(spec).unwrap();
                vec![plan(point.point().unwrap())]
            };
            let rows = points.iter().map(|p| serde_json::json!({ "canonical": p.canonical, "key": p.key }));
            let name = path.strip_prefix(Path::new(env!("CARGO_MANIFEST_DIR")).join("..")).unwrap();
            out.insert(name.display().to_string(), Value::Array(rows.collect()));
        }
        Value::Object(out)
    }

    /// A new solver version changes every key (the version is hashed in) and nothing else:
    /// `UPDATE_KEY_FIXTURE=1` rewrites the fixture then, after the version guard was regenerated.
    #[test]
    fn every_example_point_keeps_its_canonical_json_and_key() {
        let fixture = Path::new(env!("CARGO_MANIFEST_DIR")).join("src/expand/example_points.json");
        let actual = example_points();
        if std::env::var_os("UPDATE_KEY_FIXTURE").is_some() {
            std::fs::write(&fixture, serde_json::to_string_pretty(&actual).unwrap() + "\n").unwrap();
        }
        let expected: Value = serde_json::from_str(&std::fs::read_to_string(&fixture).unwrap()).unwrap();
        assert_eq!(expected.as_object().unwrap().len(), examples().len());
        for (file, rows) in expected.as_object().unwrap() {
            assert_eq!(&actual[file], rows, "{file}: a point's canonical JSON or key changed");
        }
    }
}
