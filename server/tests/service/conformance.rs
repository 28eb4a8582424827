//! Every response against the OpenAPI document, property-based (what Schemathesis did to the
//! served document, in CI): requests generated from `/api/openapi.json` for every operation,
//! valid and invalid path and query parameters and bodies (from each operation's own request
//! schema, and mutations of it), with the right token, none, or the other one, against an app
//! with done, queued and leased points. Every response must have a status the operation
//! documents, a content type it documents for that status, a JSON body that validates against
//! the documented schema, and no 5xx.
//!
//! The validator covers the JSON Schema the document uses (`$ref`, `type`, `enum`, `properties`,
//! `required`, `additionalProperties`, `items`, `prefixItems`, item counts, `oneOf`, `anyOf`,
//! `allOf`, numeric bounds). `YIELDSWEEP_CONFORMANCE_CASES` sets the requests per operation
//! (default 40); the RNG is seeded, so a run is repeatable.

use proptest::prelude::Rng;
use proptest::test_runner::{RngAlgorithm, TestRng};
use serde_json::{json, Map, Value};

use crate::harness::{spawn_app, tiny_sweep, TestApp};

/// A uniform draw in [0, 1).
fn unit(rng: &mut TestRng) -> f64 {
    (rng.next_u64() >> 11) as f64 / (1u64 << 53) as f64
}

/// A uniform index below `n`.
fn below(rng: &mut TestRng, n: usize) -> usize {
    (rng.next_u64() % n as u64) as usize
}

fn chance(rng: &mut TestRng, p: f64) -> bool {
    unit(rng) < p
}

/// Where `doc`'s `$ref` points.
fn resolve<'a>(doc: &'a Value, r: &str) -> &'a Value {
    let name = r.strip_prefix("#/components/schemas/").unwrap_or_else(|| panic!("a $ref outside the schemas: {r}"));
    &doc["components"]["schemas"][name]
}

fn is_type(v: &Value, t: &str) -> bool {
    match t {
        "null" => v.is_null(),
        "boolean" => v.is_boolean(),
        "object" => v.is_object(),
        "array" => v.is_array(),
        "string" => v.is_string(),
        "number" => v.is_number(),
        "integer" => v.as_f64().is_some_and(|x| x.fract() == 0.0),
        other => panic!("a type the validator does not know: {other}"),
    }
}

/// Why `v` does not validate against `schema`, at `at`; empty when it does.
fn violations(doc: &Value, schema: &Value, v: &Value, at: &str) -> Vec<String> {
    let mut out = Vec::new();
    let Some(s) = schema.as_object() else { return out };
    let fail = |out: &mut Vec<String>, why: String| out.push(format!("{at}: {why}"));
    if let Some(r) = s.get("$ref").and_then(Value::as_str) {
        out.extend(violations(doc, resolve(doc, r), v, at));
    }
    if let Some(t) = s.get("type") {
        let types: Vec<&str> = match t {
            Value::String(t) => vec![t],
            Value::Array(ts) => ts.iter().filter_map(Value::as_str).collect(),
            _ => vec![],
        };
        if !types.iter().any(|t| is_type(v, t)) {
            fail(&mut out, format!("{v} is not of type {t}"));
            return out;
        }
    }
    if let Some(e) = s.get("enum").and_then(Value::as_array) {
        if !e.contains(v) {
            fail(&mut out, format!("{v} is not one of {}", Value::Array(e.clone())));
        }
    }
    if let (Some(x), Some(min)) = (v.as_f64(), s.get("minimum").and_then(Value::as_f64)) {
        if x < min {
            fail(&mut out, format!("{x} < minimum {min}"));
        }
    }
    if let (Some(x), Some(max)) = (v.as_f64(), s.get("maximum").and_then(Value::as_f64)) {
        if x > max {
            fail(&mut out, format!("{x} > maximum {max}"));
        }
    }
    if let Some(o) = v.as_object() {
        for r in s.get("required").and_then(Value::as_array).into_iter().flatten() {
            if !o.contains_key(r.as_str().unwrap_or_default()) {
                fail(&mut out, format!("required {r} missing"));
            }
        }
        let props = s.get("properties").and_then(Value::as_object);
        for (k, x) in o {
            match props.and_then(|p| p.get(k)) {
                Some(p) => out.extend(violations(doc, p, x, &format!("{at}.{k}"))),
                None => match s.get("additionalProperties") {
                    Some(Value::Bool(false)) => fail(&mut out, format!("{k} is not a documented property")),
                    Some(extra @ Value::Object(_)) => out.extend(violations(doc, extra, x, &format!("{at}.{k}"))),
                    _ => {}
                },
            }
        }
    }
    if let Some(a) = v.as_array() {
        let count = |k: &str| s.get(k).and_then(Value::as_u64).map(|n| n as usize);
        if count("minItems").is_some_and(|n| a.len() < n) || count("maxItems").is_some_and(|n| a.len() > n) {
            fail(&mut out, format!("{} items", a.len()));
        }
        let prefix = s.get("prefixItems").and_then(Value::as_array).map_or(&[][..], Vec::as_slice);
        for (i, x) in a.iter().enumerate() {
            let item = prefix.get(i).or_else(|| s.get("items"));
            if let Some(item) = item {
                out.extend(violations(doc, item, x, &format!("{at}[{i}]")));
            }
        }
    }
    if let Some(all) = s.get("allOf").and_then(Value::as_array) {
        for sub in all {
            out.extend(violations(doc, sub, v, at));
        }
    }
    if let Some(any) = s.get("anyOf").and_then(Value::as_array) {
        if !any.iter().any(|sub| violations(doc, sub, v, at).is_empty()) {
            fail(&mut out, format!("{v} matches none of anyOf"));
        }
    }
    if let Some(one) = s.get("oneOf").and_then(Value::as_array) {
        let matched = one.iter().filter(|sub| violations(doc, sub, v, at).is_empty()).count();
        if matched != 1 {
            fail(&mut out, format!("{v} matches {matched} of oneOf, not one"));
        }
    }
    out
}

/// A value made from `schema`, usually valid, sometimes not (a required key dropped, a type
/// changed, an unknown key), `depth` levels at most.
fn generate(doc: &Value, schema: &Value, rng: &mut TestRng, depth: u32) -> Value {
    let s = schema.as_object().cloned().unwrap_or_default();
    if let Some(r) = s.get("$ref").and_then(Value::as_str) {
        return generate(doc, resolve(doc, r), rng, depth);
    }
    for key in ["oneOf", "anyOf", "allOf"] {
        if let Some(subs) = s.get(key).and_then(Value::as_array).filter(|a| !a.is_empty()) {
            let pick = below(rng, subs.len());
            return generate(doc, &subs[pick], rng, depth);
        }
    }
    if let Some(e) = s.get("enum").and_then(Value::as_array).filter(|a| !a.is_empty()) {
        return e[below(rng, e.len())].clone();
    }
    let types: Vec<&str> = match s.get("type") {
        Some(Value::String(t)) => vec![t.as_str()],
        Some(Value::Array(ts)) => ts.iter().filter_map(Value::as_str).collect(),
        _ => vec!["object", "string", "number", "array"],
    };
    let junk = [json!(null), json!(-1), json!(1e300), json!("x"), json!([]), json!({}), json!(true)];
    if chance(rng, 0.1) || depth == 0 {
        return junk[below(rng, junk.len())].clone();
    }
    let number = |rng: &mut TestRng| {
        let lo = s.get("minimum").or(s.get("exclusiveMinimum")).and_then(Value::as_f64).unwrap_or(0.0);
        let hi = s.get("maximum").and_then(Value::as_f64).unwrap_or(lo + 10.0);
        lo + (hi - lo) * unit(rng)
    };
    match types[below(rng, types.len())] {
        "null" => Value::Null,
        "boolean" => json!(chance(rng, 0.5)),
        "integer" => json!(number(rng).round() as i64),
        "number" => json!(number(rng)),
        "string" => json!(["", "1", "w", "1,2", "a\u{0}b", "=HYPERLINK(\"x\")", "../x"][below(rng, 7)]),
        "array" => {
            let item = s.get("items").cloned().unwrap_or(json!({}));
            let prefix = s.get("prefixItems").and_then(Value::as_array).cloned().unwrap_or_default();
            let n = if prefix.is_empty() { below(rng, 4) } else { prefix.len() };
            (0..n).map(|i| generate(doc, prefix.get(i).unwrap_or(&item), rng, depth - 1)).collect()
        }
        _ => {
            let mut o = Map::new();
            let required: Vec<String> = s
                .get("required")
                .and_then(Value::as_array)
                .map(|r| r.iter().filter_map(|k| k.as_str().map(String::from)).collect())
                .unwrap_or_default();
            for (k, p) in s.get("properties").and_then(Value::as_object).into_iter().flatten() {
                if required.contains(k) || chance(rng, 0.3) {
                    o.insert(k.clone(), generate(doc, p, rng, depth - 1));
                }
            }
            if !required.is_empty() && chance(rng, 0.1) {
                o.remove(&required[below(rng, required.len())]);
            }
            if chance(rng, 0.1) {
                o.insert("unknown_key".into(), json!(1));
            }
            Value::Object(o)
        }
    }
}

/// Values to put in a path parameter: ids that exist, ids that do not, no ids at all.
fn path_value(name: &str, rng: &mut TestRng) -> String {
    let pool: &[&str] = match name {
        "id" => &["1", "2", "3", "4", "999999", "0", "-1", "abc", "1.5", "99999999999999999999"],
        "name" => &["e1", "accumulated_e2.npy", "e1.npy", "x", "..%2Fpoints"],
        "path" => &["app.js", "style.css", "pages/list.js", "nope.js", "..%2F..%2Fetc%2Fpasswd"],
        "file" => &["fig3_flow_curves.draft.json", "nope.json", "..%2Fx"],
        _ => &["1", "x"],
    };
    pool[below(rng, pool.len())].to_string()
}

/// A query value for a parameter of `schema`: usually of its type, sometimes not.
fn query_value(doc: &Value, name: &str, schema: &Value, leases: &[String], rng: &mut TestRng) -> String {
    if name == "lease_id" && chance(rng, 0.7) {
        return leases[below(rng, leases.len())].clone();
    }
    if name == "sweeps" {
        return ["1,2", "1, 3", "1", "1,1", "1,2,3,4,5,6,7,8,9,10,11,12,13", "a,b", ""][below(rng, 7)].into();
    }
    let v = if chance(rng, 0.8) { generate(doc, schema, rng, 1) } else { json!("maybe") };
    match v {
        Value::String(s) => s,
        other => other.to_string(),
    }
}

/// `path` with its `{params}` filled.
fn fill_path(path: &str, rng: &mut TestRng) -> String {
    let mut out = String::new();
    let mut rest = path;
    while let Some(open) = rest.find('{') {
        let close = rest[open..].find('}').expect("a closed parameter") + open;
        out.push_str(&rest[..open]);
        out.push_str(&path_value(&rest[open + 1..close], rng));
        rest = &rest[close + 1..];
    }
    out.push_str(rest);
    out
}

/// The documented response for `status`: exact, then `4XX`/`5XX`, then `default`.
fn documented(responses: &Value, status: u16) -> Option<&Value> {
    let exact = status.to_string();
    let range = format!("{}XX", status / 100);
    responses.get(&exact).or_else(|| responses.get(&range)).or_else(|| responses.get("default"))
}

/// An app with done points (sweep 1), a goal sweep with a round landed and the next planned
/// (sweep 2, so its goal has a history), queued points (sweep 3) and a leased one, and the lease
/// ids a worker could hold.
async fn seeded() -> (TestApp, Vec<String>) {
    let app = spawn_app().await;
    app.post("/api/sweeps", &tiny_sweep(&[0.0, 0.5], 1)).await;
    let goal = json!({
        "scene": "one_site_flow_curve", "base": { "preset": "draft" },
        "axes": { "gd": { "range": [0.01, 1], "scale": "log" } },
        "goal": { "herschel_bulkley.sigma_c": "0.01%" }, "budget": { "core_hours": 0.5 },
    });
    app.post("/api/sweeps", &goal).await;
    app.run_all().await;
    yieldsweep_server::science::goals::advance_all(&app.state).await.unwrap();
    app.post("/api/sweeps", &tiny_sweep(&[0.1, 0.2, 0.3], 1)).await;
    let (_, lease) = app.lease("w").await;
    (app, vec![lease["lease_id"].as_str().unwrap().to_string(), "not-a-lease".into()])
}

#[tokio::test]
async fn every_response_is_documented_and_fits_its_schema() {
    let cases: usize = std::env::var("YIELDSWEEP_CONFORMANCE_CASES").ok().and_then(|n| n.parse().ok()).unwrap_or(40);
    let (app, leases) = seeded().await;
    let (_, doc) = app.get("/api/openapi.json").await;
    let mut rng = TestRng::from_seed(RngAlgorithm::ChaCha, &[34; 32]);
    let mut problems = Vec::new();
    let (mut sent, mut operations, mut accepted) = (0, 0, 0);
    for (path, item) in doc["paths"].as_object().unwrap() {
        for (method, op) in item.as_object().unwrap() {
            operations += 1;
            for _ in 0..cases {
                let mut uri = fill_path(path, &mut rng);
                let mut query = Vec::new();
                for p in op["parameters"].as_array().into_iter().flatten().filter(|p| p["in"] == "query") {
                    if p["required"] == true || chance(&mut rng, 0.5) {
                        let value = query_value(&doc, p["name"].as_str().unwrap(), &p["schema"], &leases, &mut rng);
                        query.push(format!("{}={}", p["name"].as_str().unwrap(), urlencode(&value)));
                    }
                }
                if chance(&mut rng, 0.1) {
                    query.push("undocumented=1".into());
                }
                if !query.is_empty() {
                    uri = format!("{uri}?{}", query.join("&"));
                }
                let body_schema = &op["requestBody"]["content"]["application/json"]["schema"];
                let body = match body_schema.is_null() {
                    true if op["requestBody"].is_object() => Some(b"\x00\x01 not json".to_vec()),
                    true => None,
                    false if chance(&mut rng, 0.05) => Some(b"{\"truncated\": ".to_vec()),
                    false => Some(generate(&doc, body_schema, &mut rng, 4).to_string().into_bytes()),
                };
                let token = match below(&mut rng, 10) {
                    0 => None,
                    1 => Some("Bearer not-the-token".to_string()),
                    _ => Some(format!("Bearer {}", app.token_for(&uri))),
                };
                let http = method.to_uppercase();
                sent += 1;
                if path == "/api/events" {
                    // An event stream never ends: its status only.
                    let status = app.status(&uri, token.as_deref()).await.as_u16();
                    if documented(&op["responses"], status).is_none() || status >= 500 {
                        problems.push(format!("{http} {uri}: {status} not documented"));
                    }
                    continue;
                }
                let reply = app.request(&http, &uri, body.as_deref(), token.as_deref()).await;
                let status = reply.status.as_u16();
                let what = format!("{http} {uri} -> {status}");
                accepted += usize::from(reply.status.is_success());
                if status >= 500 {
                    problems.push(format!("{what}: a 5xx: {}", reply.json()));
                    continue;
                }
                let Some(response) = documented(&op["responses"], status) else {
                    problems.push(format!("{what}: status not documented"));
                    continue;
                };
                let Some(content) = response["content"].as_object() else { continue };
                let media = reply
                    .headers
                    .get("content-type")
                    .and_then(|c| c.to_str().ok())
                    .map(|c| c.split(';').next().unwrap_or_default().trim().to_string());
                let Some(media) = media else {
                    if !reply.body.is_empty() {
                        problems.push(format!("{what}: a body without a content type"));
                    }
                    continue;
                };
                let Some(documented_media) = content.get(&media) else {
                    problems.push(format!("{what}: content type {media} not documented ({:?})", content.keys()));
                    continue;
                };
                if media == "application/json" {
                    let Ok(body) = serde_json::from_slice::<Value>(&reply.body) else {
                        problems.push(format!("{what}: not JSON"));
                        continue;
                    };
                    for v in violations(&doc, &documented_media["schema"], &body, "body") {
                        problems.push(format!("{what}: {v}"));
                    }
                }
            }
        }
    }
    eprintln!(
        "measured: {sent} requests over {operations} operations, {accepted} accepted, {} problems",
        problems.len()
    );
    assert!(operations >= 49 && accepted * 5 >= sent, "{operations} operations, {accepted} of {sent} accepted");
    assert!(problems.is_empty(), "{} responses outside the document:\n{}", problems.len(), problems.join("\n"));
}

fn urlencode(s: &str) -> String {
    s.bytes()
        .map(|b| match b {
            b'A'..=b'Z' | b'a'..=b'z' | b'0'..=b'9' | b'-' | b'_' | b'.' | b'~' => (b as char).to_string(),
            _ => format!("%{b:02X}"),
        })
        .collect()
}

/// The validator itself, on the cases the document uses.
#[test]
fn the_validator_refuses_what_the_schema_refuses() {
    let doc = json!({ "components": { "schemas": { "E": {
        "type": "object", "required": ["error"], "additionalProperties": false,
        "properties": { "error": { "type": "string" }, "field": { "type": ["string", "null"] } } } } } });
    let e = json!({ "$ref": "#/components/schemas/E" });
    assert!(violations(&doc, &e, &json!({ "error": "x", "field": null }), "b").is_empty());
    assert_eq!(violations(&doc, &e, &json!({ "field": 1 }), "b").len(), 2);
    assert_eq!(violations(&doc, &e, &json!({ "error": "x", "extra": 1 }), "b").len(), 1);
    let one =
        json!({ "oneOf": [{ "type": "integer", "minimum": 1 }, { "type": "array", "items": { "type": "integer" } }] });
    assert!(
        violations(&doc, &one, &json!(3), "b").is_empty() && violations(&doc, &one, &json!([1, 2]), "b").is_empty()
    );
    assert_eq!(violations(&doc, &one, &json!(0), "b").len(), 1);
    let triple = json!({ "type": "array", "minItems": 3, "maxItems": 3, "prefixItems": [{ "type": "number" }] });
    assert_eq!(violations(&doc, &triple, &json!(["a", 1, 2]), "b").len(), 1);
    assert_eq!(violations(&doc, &triple, &json!([1, 2]), "b").len(), 1);
}
