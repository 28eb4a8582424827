//! `GET /api/schema`: every point and sweep field, machine-readable, for the submit form and
//! the docs: its JSON type (and values), allowed range, unit, meaning, axis label, the scenes and
//! models it applies to and its default in each; the observables a steady state averages;
//! every scalar a point may report; and the goals each scene serves (`science::planner::GOALS`).
//!
//! The point fields are the core's table (`spec::FIELDS`), the observables and scalars its
//! registry (`Observable::ALL`, `observable::scalars`); where a field applies and what its default is come from running the
//! core's normalization itself, so the schema cannot drift from what a submission meets.

use std::sync::OnceLock;

use axum::Json;
use serde_json::{json, Map, Value};
use yieldsweep_core::observable::{self, Observable};
use yieldsweep_core::spec::{Field, ModelKind, PointSpec, Preset, SceneKind, FIELDS};

use crate::expand::MAX_BUDGET_CORE_HOURS;
use crate::http::routes::Routes;
use crate::science::planner;

pub fn routes() -> Routes {
    Routes::new().get("/api/schema", schema_json)
}

#[utoipa::path(get, path = "/api/schema", tag = "sweeps",
    responses((status = 200, description = "Every point and sweep field: JSON type (and values), allowed range, \
        unit, meaning, axis label, the scenes and models it applies to and its default in each, from the core's own \
        field table and normalization; the observables a steady state averages (name, label, symbol, unit, whether \
        a target may name it) and every scalar a point may report (name, label, symbol, unit)", body = Object)))]
pub(crate) async fn schema_json() -> Json<Value> {
    Json(schema().clone())
}

/// One of the sweep's own fields.
struct SweepField {
    name: &'static str,
    kind: &'static str,
    meaning: &'static str,
    /// Its default, as JSON (`None`: no default; leaving it out means what its meaning says).
    default: Option<&'static str>,
    /// The rule of its allowed values (`None`: any value of its type).
    allowed: Option<&'static str>,
}

/// The sweep's own fields.
const SWEEP_MEANINGS: [SweepField; 9] = [
    SweepField {
        name: "name",
        kind: "string",
        meaning: "a name for the sweep",
        default: Some("\"\""),
        allowed: None,
    },
    SweepField {
        name: "scene",
        kind: "string",
        meaning: "the scene of every point",
        default: None,
        allowed: Some("one of `scenes`"),
    },
    SweepField {
        name: "base",
        kind: "object",
        meaning: "the point fields every point shares",
        default: Some("{}"),
        allowed: Some("point fields (`point`), not `scene` or `start_from`"),
    },
    SweepField {
        name: "axes",
        kind: "object",
        meaning: "point fields that vary: a list of values, {\"linspace\": [start, stop, count]} or {\"logspace\": [start_exp, stop_exp, count]}",
        default: Some("{}"),
        allowed: Some("point fields not in base; count >= 1; at most the server's --max-points points in all (seeds included)"),
    },
    SweepField {
        name: "seeds",
        kind: "integer or array",
        meaning: "N for seeds 1..=N, or a list of distinct seeds",
        default: None,
        allowed: Some("N in [1, the server's --max-points], or a non-empty list of distinct unsigned integers; not with base.seed"),
    },
    SweepField {
        name: "keep_state",
        kind: "boolean",
        meaning: "keep each point's final state, for /api/points/{id}/state.npz",
        default: Some("false"),
        allowed: None,
    },
    SweepField {
        name: "continue_along",
        kind: "string",
        meaning: "an axis whose points run as chains, each from the end state of the one before",
        default: None,
        allowed: Some("the name of an axis of the sweep, of a scene that chains"),
    },
    SweepField {
        name: "goal",
        kind: "object",
        meaning: "a sweep-level result and the error it must reach, {\"herschel_bulkley.sigma_c\": \"0.5%\"}: the planner chooses the points (docs/ADAPTIVE.md)",
        default: None,
        allowed: Some("one of the scene's `goals`, to a relative error \"x%\" or an absolute one; with a budget and the goal's axis (gd, p or alpha) a range (for a mean, annealed.overshoot, alpha's values listed), not with seeds or keep_state; continue_along only along the goal's axis, where the scene chains (flow_curve along gd, failure_envelope along p, non_uniform_yielding along alpha)"),
    },
    SweepField {
        name: "budget",
        kind: "object",
        meaning: "what a goal sweep may spend: {\"core_hours\": h} at this server's measured cost rates",
        default: None,
        allowed: Some("core_hours in (0, 8760]; only with a goal"),
    },
];

/// The names a choice field takes, as JSON.
fn values_of(name: &str) -> Option<Value> {
    Field::named(name).and_then(|f| f.values).map(|names| names().into_iter().map(Value::from).collect())
}

/// The settings a point can be in: each scene with each model it runs, strain-controlled,
/// steady_state also under stress control, local_friction also by flow.
pub fn contexts() -> Vec<Map<String, Value>> {
    let mut out = Vec::new();
    for scene in SceneKind::ALL {
        let models = match scene.model() {
            Some(m) => vec![m],
            None => vec![ModelKind::OneSite, ModelKind::Lattice],
        };
        for model in models {
            let base = json!({ "scene": scene, "model": model });
            let Value::Object(base) = base else { unreachable!() };
            out.push(base.clone());
            if scene == SceneKind::SteadyState {
                let mut stress = base.clone();
                stress.extend([("control".into(), json!("stress")), ("sigma".into(), json!(1))]);
                out.push(stress);
            }
            if scene == SceneKind::LocalFriction {
                let mut flow = base;
                flow.insert("critical".into(), json!("flow"));
                out.push(flow);
            }
        }
    }
    out
}

/// The normalized spec of `fields`, as JSON, or the field it was refused for.
fn normalized(fields: &Map<String, Value>) -> Result<Map<String, Value>, String> {
    let spec: PointSpec = serde_json::from_value(Value::Object(fields.clone())).map_err(|e| e.to_string())?;
    let normalized = spec.normalized().map_err(|e| e.field)?;
    match serde_json::to_value(&normalized).expect("a spec serialises") {
        Value::Object(m) => Ok(m),
        _ => unreachable!("a spec serialises as an object"),
    }
}

fn schema() -> &'static Value {
    static SCHEMA: OnceLock<Value> = OnceLock::new();
    SCHEMA.get_or_init(build)
}

fn build() -> Value {
    let contexts = contexts();
    // Each context's defaults under each preset (the first is the default preset).
    let presets: Vec<Value> = std::iter::once(Preset::default())
        .chain(Preset::ALL.into_iter().filter(|p| *p != Preset::default()))
        .map(|p| json!(p))
        .collect();
    let defaults: Vec<Vec<Map<String, Value>>> = contexts
        .iter()
        .map(|c| {
            presets
                .iter()
                .map(|p| {
                    let mut with = c.clone();
                    with.insert("preset".into(), p.clone());
                    normalized(&with).expect("every context normalizes")
                })
                .collect()
        })
        .collect();
    let fields: Vec<Value> = FIELDS
        .iter()
        .map(|f| {
            let mut applies = Vec::new();
            let mut default_values = Vec::new();
            for (context, by_preset) in contexts.iter().zip(&defaults) {
                let value = &by_preset[0].get(f.name);
                let example = f
                    .example
                    .map(|e| serde_json::from_str(e).expect("an example is JSON"))
                    .or_else(|| value.cloned())
                    .or_else(|| defaults.iter().find_map(|d| d[0].get(f.name).cloned()));
                let mut with = context.clone();
                if let Some(example) = example {
                    with.insert(f.name.into(), example);
                }
                if normalized(&with).err().as_deref() == Some(f.name) {
                    continue;
                }
                applies.push(Value::Object(context.clone()));
                if let Some(value) = value {
                    let mut entry = context.clone();
                    entry.insert("value".into(), (*value).clone());
                    let varies = by_preset.iter().any(|d| d.get(f.name) != Some(value));
                    if varies && f.name != "preset" {
                        let per: Map<String, Value> = presets
                            .iter()
                            .zip(by_preset)
                            .map(|(p, d)| {
                                (p.as_str().unwrap().to_string(), d.get(f.name).cloned().unwrap_or(Value::Null))
                            })
                            .collect();
                        entry.insert("by_preset".into(), Value::Object(per));
                    }
                    default_values.push(Value::Object(entry));
                }
            }
            let range = f.range.map(|r| {
                json!({
                    "min": r.min, "max": r.max.filter(|m| m.is_finite()), "min_exclusive": r.min_open,
                    "integer": r.integer, "even": r.even, "max_rule": r.max_rule,
                })
            });
            json!({
                "name": f.name, "type": f.kind, "values": values_of(f.name), "range": range, "unit": f.unit,
                "meaning": f.meaning, "applies": applies, "defaults": default_values,
                "axis_label": f.axis.map(|a| a.label),
            })
        })
        .collect();
    let sweep: Vec<Value> = SWEEP_MEANINGS
        .iter()
        .map(|f| {
            let default: Option<Value> = f.default.map(|d| serde_json::from_str(d).expect("a default is JSON"));
            json!({ "name": f.name, "type": f.kind, "meaning": f.meaning, "default": default, "allowed": f.allowed })
        })
        .collect();
    let observables: Vec<Value> = Observable::ALL
        .into_iter()
        .map(|o| {
            let i = o.info();
            json!({ "name": i.name, "label": i.label, "symbol": i.symbol, "unit": i.unit, "takes_target": o.takes_target() })
        })
        .collect();
    let scalars: Vec<Value> = observable::scalars()
        .map(|s| json!({ "name": s.name, "label": s.label, "symbol": s.symbol, "unit": s.unit }))
        .collect();
    let goals: Map<String, Value> =
        planner::GOALS.iter().map(|(scene, goals)| (scene.to_string(), json!(goals))).collect();
    json!({
        "point": fields, "sweep": sweep, "scenes": values_of("scene"), "models": values_of("model"), "presets": presets,
        "observables": observables, "scalars": scalars, "goals": goals,
    })
}

/// Point fields a sweep's `base` and `axes` may not set: the scene is the sweep's, a chain's
/// start is the server's, and seeds are the sweep's `seeds`, not an axis.
const NOT_IN_BASE: [&str; 2] = ["scene", "start_from"];
const NOT_AN_AXIS: [&str; 3] = ["scene", "start_from", "seed"];

/// A point field as JSON Schema: its type, its names (a choice, or a list of them), its static
/// range (`min_exclusive`, an even integer); a range whose bound depends on other fields says so
/// in the description, which validation checks with the rest of the point.
fn field_json_schema(f: &Field) -> Value {
    let mut s = Map::new();
    match (f.kind, values_of(f.name)) {
        ("array", Some(names)) => {
            s.insert("type".into(), json!("array"));
            s.insert("items".into(), json!({ "type": "string", "enum": names }));
        }
        (kind, Some(names)) => {
            s.insert("type".into(), json!(kind));
            s.insert("enum".into(), names);
        }
        (kind, None) => {
            s.insert("type".into(), json!(kind));
        }
    }
    let mut about = f.meaning.to_string();
    if !f.unit.is_empty() {
        about.push_str(&format!(" ({})", f.unit));
    }
    if let Some(r) = f.range {
        if let Some(min) = r.min {
            s.insert(if r.min_open { "exclusiveMinimum" } else { "minimum" }.into(), json!(min));
        }
        if let Some(max) = r.max.filter(|m| m.is_finite()) {
            s.insert("maximum".into(), json!(max));
        }
        if r.even {
            s.insert("multipleOf".into(), json!(2));
        }
        if let Some(rule) = r.max_rule {
            about.push_str(&format!("; at most {rule}"));
        }
    }
    if f.name == "target" {
        let names: Vec<&str> =
            Observable::ALL.into_iter().filter(|o| o.takes_target()).map(|o| o.info().name).collect();
        s.insert("propertyNames".into(), json!({ "enum": names }));
    }
    s.insert("description".into(), json!(about));
    Value::Object(s)
}

/// The JSON Schema of a sweep spec, the body of `POST /api/sweeps`, from the same tables the
/// expansion validates with (`spec::FIELDS`, [`SWEEP_MEANINGS`]): each field's type, names and
/// static range, the sweep's own fields, and no other key. What depends on several fields (where
/// a field applies, `dt` under its stability bound, `min_strain` under `max_strain`, at most
/// `--max-points` points) is checked on submission and refused naming the field.
pub fn sweep_json_schema() -> Value {
    let base: Map<String, Value> = FIELDS
        .iter()
        .filter(|f| !NOT_IN_BASE.contains(&f.name))
        .map(|f| (f.name.to_string(), field_json_schema(f)))
        .collect();
    let generator = |first: &str, second: &str| {
        json!({
            "type": "array", "minItems": 3, "maxItems": 3,
            "prefixItems": [{ "type": "number", "description": first }, { "type": "number", "description": second },
                            { "type": "integer", "minimum": 1, "description": "count" }],
        })
    };
    let axes: Map<String, Value> = FIELDS
        .iter()
        .filter(|f| !NOT_AN_AXIS.contains(&f.name))
        .map(|f| {
            let values = json!({ "type": "array", "minItems": 1, "items": field_json_schema(f) });
            let of = if f.kind == "number" {
                let mut forms = vec![
                    values,
                    json!({ "type": "object", "required": ["linspace"], "additionalProperties": false,
                      "properties": { "linspace": generator("start", "stop") } }),
                    json!({ "type": "object", "required": ["logspace"], "additionalProperties": false,
                      "properties": { "logspace": generator("start exponent", "stop exponent") } }),
                ];
                if planner::kind::goal_axes().contains(&f.name) {
                    // A goal sweep's range of the goal's axis, which its planner chooses from.
                    let (items, description) = if f.name == "gd" {
                        (json!({ "type": "number", "exclusiveMinimum": 0 }), "0 < lo < hi; log unless given")
                    } else {
                        (json!({ "type": "number" }), "lo < hi; linear unless given, 0 < lo for log")
                    };
                    forms.push(json!({ "type": "object", "required": ["range"], "additionalProperties": false,
                      "description": format!("a goal sweep's range of {}, {description} (only with a goal on it)", f.name),
                      "properties": {
                        "range": { "type": "array", "minItems": 2, "maxItems": 2, "items": items },
                        "scale": { "type": "string", "enum": ["log", "linear"] } } }));
                }
                json!({ "oneOf": forms })
            } else {
                values
            };
            (f.name.to_string(), of)
        })
        .collect();
    let about = |name: &str| {
        let f = SWEEP_MEANINGS.iter().find(|f| f.name == name).expect("a sweep field");
        match f.allowed {
            Some(allowed) => format!("{}; {allowed}", f.meaning),
            None => f.meaning.to_string(),
        }
    };
    let axis_names: Vec<&str> = axes.keys().map(String::as_str).collect();
    let goal_names = planner::goal_names();
    json!({
        "type": "object",
        "additionalProperties": false,
        "description": "A sweep: base + each combination of the axes + each seed, in the scene (docs/SPECS.md; \
                        every field with its default per scene: GET /api/schema)",
        "properties": {
            "name": { "type": "string", "description": format!("{}; without NUL (U+0000)", about("name")) },
            "scene": { "type": "string", "enum": values_of("scene"), "description": about("scene") },
            "base": { "type": "object", "additionalProperties": false, "properties": base,
                      "description": about("base") },
            "axes": { "type": "object", "additionalProperties": false, "properties": axes,
                      "description": about("axes") },
            "seeds": { "description": about("seeds"), "oneOf": [
                { "type": "integer", "minimum": 1 },
                { "type": "array", "minItems": 1, "uniqueItems": true, "items": { "type": "integer", "minimum": 0 } },
            ]},
            "keep_state": { "type": "boolean", "description": about("keep_state") },
            "continue_along": { "type": "string", "enum": axis_names, "description": about("continue_along") },
            "goal": { "type": "object", "minProperties": 1, "maxProperties": 1, "description": about("goal"),
                      "propertyNames": { "enum": goal_names },
                      "additionalProperties": { "oneOf": [
                          { "type": "string", "description": "a relative error \"x%\", x in (0, 100]" },
                          { "type": "number", "exclusiveMinimum": 0 },
                      ]}},
            "budget": { "type": "object", "required": ["core_hours"], "additionalProperties": false,
                        "description": about("budget"),
                        "properties": { "core_hours": { "type": "number", "exclusiveMinimum": 0,
                                                        "maximum": MAX_BUDGET_CORE_HOURS } } },
        },
    })
}

/// The field names a serde-derived struct accepts, from its refusal of an unknown one.
#[cfg(test)]
fn serde_fields<T: serde::de::DeserializeOwned>() -> Vec<String> {
    let e = serde_json::from_value::<T>(json!({ "\u{1}": 0 })).err().expect("an unknown field is refused").to_string();
    let list = e.split_once("expected one of ").expect("serde lists the fields").1;
    list.split(", ").map(|f| f.trim_matches('`').to_string()).collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::expand::{expand, SweepSpec, SWEEP_FIELDS};

    #[test]
    fn every_point_and_sweep_field_is_in_the_schema() {
        let point: Vec<&str> = FIELDS.iter().map(|f| f.name).collect();
        for name in serde_fields::<PointSpec>() {
            assert!(point.contains(&name.as_str()), "PointSpec field {name} is not in the schema (FIELDS)");
        }
        assert_eq!(point.len(), serde_fields::<PointSpec>().len(), "the schema names a field PointSpec lacks");
        for f in FIELDS.iter().filter(|f| f.values.is_some()) {
            for name in (f.values.unwrap())() {
                let value = if f.kind == "array" { json!([name]) } else { json!(name) };
                let parsed = serde_json::from_value::<PointSpec>(json!({ f.name: value }));
                assert!(parsed.is_ok(), "{} = {name:?} is not what serde accepts: {:?}", f.name, parsed.err());
            }
        }
        let sweep: Vec<&str> = SWEEP_MEANINGS.iter().map(|f| f.name).collect();
        assert_eq!(serde_fields::<SweepSpec>(), SWEEP_FIELDS);
        assert_eq!(sweep, SWEEP_FIELDS, "every sweep field in the schema, in order");
    }

    /// The dashboard heads its columns from `scalars`: every scalar of the core's registry is
    /// there, a scene's own (the annealed overshoot) as well as an observable's, with its symbol.
    #[test]
    fn the_schema_lists_every_scalar_a_point_reports() {
        let listed = schema()["scalars"].as_array().expect("scalars").clone();
        assert_eq!(listed.len(), yieldsweep_core::observable::scalars().count());
        let named = |n: &str| listed.iter().find(|s| s["name"] == n).cloned().unwrap_or_else(|| panic!("{n}"));
        assert_eq!(named("sigma")["symbol"], "⟨σ⟩");
        assert_eq!(named("overshoot")["label"], "stress overshoot σ_peak − σ_flow");
        assert_eq!(named("theta_plus")["unit"], "degrees");
    }

    #[test]
    fn the_goals_are_the_planners_and_the_budgets_bound_the_expansions() {
        let schema = schema();
        assert_eq!(schema["goals"]["flow_curve"], json!(planner::goals_of("flow_curve")));
        let budget = SWEEP_MEANINGS.iter().find(|f| f.name == "budget").unwrap();
        let bound = format!("(0, {}]", crate::expand::MAX_BUDGET_CORE_HOURS);
        assert!(budget.allowed.unwrap().contains(&bound), "{:?}", budget.allowed);
    }

    #[test]
    fn the_sweep_defaults_are_what_a_sweep_without_them_gets() {
        let defaults: Map<String, Value> = SWEEP_MEANINGS
            .iter()
            .filter_map(|f| Some((f.name.to_string(), serde_json::from_str(f.default?).expect("JSON"))))
            .collect();
        let parsed: SweepSpec = serde_json::from_value(Value::Object(defaults)).expect("the defaults parse");
        assert_eq!(format!("{parsed:?}"), format!("{:?}", SweepSpec::default()));
    }

    #[test]
    fn every_field_applies_somewhere_and_scenes_get_their_defaults() {
        let schema = schema();
        for f in schema["point"].as_array().unwrap() {
            assert!(!f["applies"].as_array().unwrap().is_empty(), "{} applies nowhere", f["name"]);
        }
        let l = schema["point"].as_array().unwrap().iter().find(|f| f["name"] == "L").unwrap();
        let of = |scene: &str| {
            l["defaults"].as_array().unwrap().iter().find(|d| d["scene"] == scene).unwrap()["value"].clone()
        };
        assert_eq!((of("steady_state"), of("non_uniform_yielding")), (json!(32), json!(128)));
        let windows = schema["point"].as_array().unwrap().iter().find(|f| f["name"] == "windows").unwrap();
        let applies: Vec<&Value> = windows["applies"].as_array().unwrap().iter().map(|c| &c["scene"]).collect();
        assert_eq!(applies, [&json!("slip_orientation")]);
        assert!(windows["defaults"][0]["by_preset"].is_object(), "the preset scales the windows: {windows}");
    }

    /// Schemathesis found the documented body of `POST /api/sweeps` looser than what the
    /// server accepts (any object): the JSON Schema states each field's type, names and range,
    /// and every example spec of `examples/sweeps/` fits it.
    #[test]
    fn the_sweep_json_schema_states_the_fields_ranges_and_names() {
        let schema = sweep_json_schema();
        let base = &schema["properties"]["base"]["properties"];
        assert_eq!(
            base["L"],
            json!({ "type": "integer", "minimum": 4.0, "maximum": 4096.0, "multipleOf": 2,
            "description": base["L"]["description"] })
        );
        assert_eq!(base["gd"]["exclusiveMinimum"], 0.0);
        assert!(base["dt"]["description"].as_str().unwrap().contains("at most the explicit stability bound"));
        assert_eq!(base["potential"]["enum"], json!(["smooth", "cuspy", "stochastic"]));
        assert!(base.get("scene").is_none() && base.get("start_from").is_none());
        let axes = &schema["properties"]["axes"]["properties"];
        assert!(axes.get("seed").is_none() && axes["alpha"]["oneOf"].is_array() && axes["L"]["type"] == "array");
        assert_eq!(schema["properties"]["scene"]["enum"], values_of("scene").unwrap());
        let mut names: Vec<&str> = schema["properties"].as_object().unwrap().keys().map(String::as_str).collect();
        names.sort_unstable();
        let mut sweep = SWEEP_FIELDS.to_vec();
        sweep.sort_unstable();
        assert_eq!(names, sweep);
    }

    /// For each range, a value just outside is refused naming the field and the field's
    /// default inside is accepted, in the first setting the field applies to.
    #[test]
    fn each_range_refuses_just_outside_and_accepts_inside() {
        let schema = schema();
        let mut checked = 0;
        for (f, s) in FIELDS.iter().zip(schema["point"].as_array().unwrap()) {
            let Some(range) = f.range else { continue };
            let context = s["applies"][0].as_object().unwrap().clone();
            let submit = |value: Value| {
                let mut base = context.clone();
                let scene = base.remove("scene").unwrap();
                base.insert(f.name.into(), value);
                expand(&json!({ "scene": scene, "base": base }), 10)
            };
            let inside = s["defaults"].as_array().unwrap().iter().find(|d| context.iter().all(|(k, v)| &d[k] == v));
            let inside =
                inside.map_or_else(|| serde_json::from_str(f.example.unwrap()).unwrap(), |d| d["value"].clone());
            assert!(submit(inside.clone()).is_ok(), "{} = {inside}: {:?}", f.name, submit(inside.clone()).err());
            let step = |x: f64| if range.integer { 1.0 } else { x.abs().max(1.0) * 1e-6 };
            let mut outside = Vec::new();
            if let Some(min) = range.min {
                outside.push(if range.min_open { min } else { min - step(min) });
            }
            if let Some(max) = range.max.filter(|m| m.is_finite()) {
                outside.push(max + step(max) * if range.even { 2.0 } else { 1.0 });
            }
            for x in outside {
                let value = if range.integer { json!(x as i64) } else { json!(x) };
                let e = submit(value.clone()).expect_err(&format!("{} = {value} accepted", f.name));
                assert_eq!(e.field, format!("base.{}", f.name), "{} = {value}: {e}", f.name);
                checked += 1;
            }
        }
        assert!(checked >= 30, "{checked} bounds checked");
    }
}
