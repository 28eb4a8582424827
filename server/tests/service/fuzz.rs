//! Sweep specs fuzzed through the in-process app: random JSON, and the example specs of
//! `examples/sweeps/` mutated (a field dropped, a type changed, NaN, huge or negative numbers,
//! unknown keys, deep nesting, truncated or corrupted text). Every one must be answered without
//! a panic or a 5xx; every refusal must be a JSON error naming a field and leave every table's
//! row count unchanged; every acceptance must be a 201 that adds one sweep.
//!
//! `YIELDSWEEP_FUZZ_CASES` sets the count (default 10000); the RNG is seeded, so a run is
//! repeatable (a failure is shrunk and printed by proptest).

use std::cell::RefCell;
use std::collections::BTreeMap;
use std::time::Instant;

use axum::http::StatusCode;
use proptest::prelude::*;
use proptest::test_runner::{Config as ProptestConfig, RngAlgorithm, TestCaseError, TestRng, TestRunner};
use serde_json::{Map, Value};

use yieldsweep_core::spec::FIELDS;
use yieldsweep_server::expand::SWEEP_FIELDS;

use crate::harness::spawn_app_with;

/// Keys a spec may have, at the top, in `base`, in `axes`, and in an axis: the sweep's fields,
/// every point field of the core's table, the axis generators, and some of the names fields take.
fn keys() -> Vec<&'static str> {
    let words =
        ["linspace", "logspace", "one_site", "lattice", "steady_state", "annealed", "euler", "heun", "accumulated_e2"];
    SWEEP_FIELDS.into_iter().chain(FIELDS.iter().map(|f| f.name)).chain(words).collect()
}

/// Numbers at and beyond the edges of the allowed ranges.
const NUMBERS: [f64; 24] = [
    0.0,
    -0.0,
    1.0,
    -1.0,
    2.0,
    4.0,
    4096.0,
    4098.0,
    1e4,
    1e5,
    1e9,
    1e15,
    1e300,
    -1e300,
    f64::MAX,
    f64::MIN,
    f64::MIN_POSITIVE,
    5e-324,
    0.0253,
    0.5,
    -2.0,
    17.0,
    1e-9,
    18446744073709551615.0,
];

/// Text put in place of a number token, or inserted anywhere: none of it is JSON.
const JUNK: [&str; 10] = ["NaN", "Infinity", "-Infinity", "1e999", "-1e999", "0x10", "+1", ".5", "\u{0}", "\u{fffd}"];

fn leaf() -> impl Strategy<Value = Value> {
    prop_oneof![
        Just(Value::Null),
        any::<bool>().prop_map(Value::Bool),
        any::<i64>().prop_map(Value::from),
        any::<u64>().prop_map(Value::from),
        any::<f64>().prop_map(|x| serde_json::Number::from_f64(x).map_or(Value::Null, Value::Number)),
        prop::sample::select(&NUMBERS[..])
            .prop_map(|x| serde_json::Number::from_f64(x).map_or(Value::Null, Value::Number)),
        prop::sample::select(keys()).prop_map(Value::from),
        "\\PC{0,12}".prop_map(Value::from),
    ]
}

fn key() -> impl Strategy<Value = String> {
    prop_oneof![3 => prop::sample::select(keys()).prop_map(String::from), 1 => "\\PC{0,10}"]
}

fn json() -> impl Strategy<Value = Value> {
    leaf().prop_recursive(4, 48, 6, |inner| {
        prop_oneof![
            prop::collection::vec(inner.clone(), 0..6).prop_map(Value::Array),
            prop::collection::vec((key(), inner), 0..6).prop_map(|kv| Value::Object(kv.into_iter().collect())),
        ]
    })
}

/// An object of point fields, some values well-typed, some not.
fn fields() -> impl Strategy<Value = Value> {
    prop::collection::vec((key(), prop_oneof![3 => leaf(), 1 => json()]), 0..8)
        .prop_map(|kv| Value::Object(kv.into_iter().collect()))
}

/// A random object shaped like a sweep spec, so it gets past the first checks.
fn shaped_spec() -> impl Strategy<Value = Value> {
    let axis = prop_oneof![
        prop::collection::vec(leaf(), 0..5).prop_map(Value::Array),
        (prop::sample::select(vec!["linspace", "logspace", "range"]), prop::collection::vec(leaf(), 0..4)).prop_map(
            |(g, args)| {
                let mut m = Map::new();
                m.insert(g.to_string(), Value::Array(args));
                Value::Object(m)
            }
        ),
        leaf(),
    ];
    let axes = prop::collection::vec((key(), axis), 0..4).prop_map(|kv| Value::Object(kv.into_iter().collect()));
    (
        prop::option::of(leaf()),
        prop::option::of(leaf()),
        prop::option::of(fields()),
        prop::option::of(axes),
        prop::option::of(prop_oneof![leaf(), prop::collection::vec(leaf(), 0..4).prop_map(Value::Array)]),
    )
        .prop_map(|(name, scene, base, axes, seeds)| {
            let mut m = Map::new();
            for (k, v) in [("name", name), ("scene", scene), ("base", base), ("axes", axes), ("seeds", seeds)] {
                if let Some(v) = v {
                    m.insert(k.to_string(), v);
                }
            }
            Value::Object(m)
        })
}

/// One change to a parsed spec, at the node `at` (an index into its nodes, modulo their count).
#[derive(Debug, Clone)]
enum Edit {
    Drop { at: usize },
    Replace { at: usize, with: Value },
    InsertKey { at: usize, key: String, value: Value },
    Nest { at: usize, depth: usize, in_arrays: bool },
}

/// One change to the text of a spec, at byte `at` (modulo its length).
#[derive(Debug, Clone)]
enum TextEdit {
    Truncate { at: usize },
    NumberToJunk { nth: usize, junk: &'static str },
    Insert { at: usize, bytes: Vec<u8> },
    DuplicateKey { nth: usize },
}

fn edit() -> impl Strategy<Value = Edit> {
    prop_oneof![
        any::<usize>().prop_map(|at| Edit::Drop { at }),
        (any::<usize>(), json()).prop_map(|(at, with)| Edit::Replace { at, with }),
        (any::<usize>(), key(), json()).prop_map(|(at, key, value)| Edit::InsertKey { at, key, value }),
        (any::<usize>(), 1..300usize, any::<bool>()).prop_map(|(at, depth, in_arrays)| Edit::Nest {
            at,
            depth,
            in_arrays
        }),
    ]
}

fn text_edit() -> impl Strategy<Value = TextEdit> {
    prop_oneof![
        any::<usize>().prop_map(|at| TextEdit::Truncate { at }),
        (any::<usize>(), prop::sample::select(&JUNK[..])).prop_map(|(nth, junk)| TextEdit::NumberToJunk { nth, junk }),
        (any::<usize>(), prop::collection::vec(any::<u8>(), 1..4))
            .prop_map(|(at, bytes)| TextEdit::Insert { at, bytes }),
        any::<usize>().prop_map(|nth| TextEdit::DuplicateKey { nth }),
    ]
}

/// The paths (object keys and array indices) of every node of `v`, the root first.
fn paths(v: &Value) -> Vec<Vec<Value>> {
    let mut out = vec![Vec::new()];
    let mut i = 0;
    while i < out.len() {
        let path = out[i].clone();
        match node(v, &path) {
            Value::Object(m) => out.extend(m.keys().map(|k| [path.clone(), vec![Value::from(k.as_str())]].concat())),
            Value::Array(a) => out.extend((0..a.len()).map(|j| [path.clone(), vec![Value::from(j)]].concat())),
            _ => {}
        }
        i += 1;
    }
    out
}

fn node<'a>(v: &'a Value, path: &[Value]) -> &'a Value {
    path.iter().fold(v, |v, step| match step {
        Value::String(k) => &v[k.as_str()],
        _ => &v[step.as_u64().unwrap() as usize],
    })
}

fn node_mut<'a>(v: &'a mut Value, path: &[Value]) -> &'a mut Value {
    path.iter().fold(v, |v, step| match step {
        Value::String(k) => &mut v[k.as_str()],
        _ => &mut v[step.as_u64().unwrap() as usize],
    })
}

fn apply(spec: &mut Value, edit: &Edit) {
    let all = paths(spec);
    let pick = |at: usize| all[at % all.len()].clone();
    match edit {
        Edit::Drop { at } => {
            let path = pick(*at);
            if let Some((last, parent)) = path.split_last() {
                match (node_mut(spec, parent), last) {
                    (Value::Object(m), Value::String(k)) => {
                        m.remove(k);
                    }
                    (Value::Array(a), i) => {
                        a.remove(i.as_u64().unwrap() as usize);
                    }
                    _ => {}
                }
            }
        }
        Edit::Replace { at, with } => *node_mut(spec, &pick(*at)) = with.clone(),
        Edit::InsertKey { at, key, value } => {
            if let Value::Object(m) = node_mut(spec, &pick(*at)) {
                m.insert(key.clone(), value.clone());
            }
        }
        Edit::Nest { at, depth, in_arrays } => {
            let target = node_mut(spec, &pick(*at));
            for _ in 0..*depth {
                let inner = target.take();
                *target = if *in_arrays {
                    Value::Array(vec![inner])
                } else {
                    Value::Object(Map::from_iter([("linspace".to_string(), inner)]))
                };
            }
        }
    }
}

/// Byte offsets of the starts of number tokens (outside strings, roughly) and of keys.
fn starts(text: &[u8], of_numbers: bool) -> Vec<(usize, usize)> {
    let mut out = Vec::new();
    let mut i = 0;
    while i < text.len() {
        let b = text[i];
        if of_numbers && (b == b'-' || b.is_ascii_digit()) && i > 0 && b":[, ".contains(&text[i - 1]) {
            let end = i + text[i..].iter().take_while(|c| b"-+.eE0123456789".contains(c)).count();
            out.push((i, end));
            i = end;
        } else if !of_numbers && b == b'"' {
            let end = i + 1 + text[i + 1..].iter().take_while(|&&c| c != b'"').count();
            if text.get(end + 1) == Some(&b':') {
                out.push((i, (end + 2).min(text.len())));
            }
            i = end + 1;
        } else {
            i += 1;
        }
    }
    out
}

fn apply_text(text: &mut Vec<u8>, edit: &TextEdit) {
    match edit {
        TextEdit::Truncate { at } => text.truncate(at % (text.len() + 1)),
        TextEdit::NumberToJunk { nth, junk } => {
            let spots = starts(text, true);
            if !spots.is_empty() {
                let (a, b) = spots[nth % spots.len()];
                text.splice(a..b, junk.bytes());
            }
        }
        TextEdit::Insert { at, bytes } => {
            let at = at % (text.len() + 1);
            text.splice(at..at, bytes.iter().copied());
        }
        TextEdit::DuplicateKey { nth } => {
            let spots = starts(text, false);
            if !spots.is_empty() {
                // `"key": 1, "key": ...`: the key again, with a value, before the original.
                let (a, b) = spots[nth % spots.len()];
                let copy: Vec<u8> = text[a..b].iter().copied().chain(*b"1, ").collect();
                text.splice(a..a, copy);
            }
        }
    }
}

fn examples() -> Vec<Value> {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../examples/sweeps");
    let mut files: Vec<_> = std::fs::read_dir(dir).unwrap().map(|e| e.unwrap().path()).collect();
    files.sort();
    files.iter().map(|f| serde_json::from_str(&std::fs::read_to_string(f).unwrap()).unwrap()).collect()
}

/// A body to submit, and which kind of case it is.
fn body(examples: Vec<Value>) -> impl Strategy<Value = (&'static str, Vec<u8>)> {
    let n = examples.len();
    let mutated = (0..n, prop::collection::vec(edit(), 0..4), prop::collection::vec(text_edit(), 0..2)).prop_map(
        move |(i, edits, text_edits)| {
            let mut spec = examples[i].clone();
            for e in &edits {
                apply(&mut spec, e);
            }
            let mut text = spec.to_string().into_bytes();
            for e in &text_edits {
                apply_text(&mut text, e);
            }
            ("mutated example", text)
        },
    );
    prop_oneof![
        2 => mutated,
        1 => shaped_spec().prop_map(|v| ("random spec-shaped", v.to_string().into_bytes())),
        1 => json().prop_map(|v| ("random JSON", v.to_string().into_bytes())),
    ]
}

#[test]
fn random_and_mutated_specs_never_panic_never_5xx_and_refusals_write_nothing() {
    let cases = std::env::var("YIELDSWEEP_FUZZ_CASES").ok().and_then(|n| n.parse().ok()).unwrap_or(10_000);
    let rt = tokio::runtime::Builder::new_current_thread().enable_all().build().unwrap();
    // A small point cap keeps accepted sweeps cheap; the examples' paper sizes meet it.
    let app = rt.block_on(spawn_app_with(|c| c.max_points = 300));
    let authorization = format!("Bearer {}", app.state.tokens.api.secret().expose());
    let config = ProptestConfig { cases, failure_persistence: None, ..ProptestConfig::default() };
    let mut runner = TestRunner::new_with_rng(config, TestRng::deterministic_rng(RngAlgorithm::ChaCha));
    let tally: RefCell<BTreeMap<(&str, u16), usize>> = RefCell::default();
    let start = Instant::now();
    let outcome = runner.run(&body(examples()), |(kind, body)| {
        rt.block_on(async {
            let before = app.row_counts().await;
            let reply = app.request("POST", "/api/sweeps", Some(&body), Some(&authorization)).await;
            *tally.borrow_mut().entry((kind, reply.status.as_u16())).or_default() += 1;
            let text = String::from_utf8_lossy(&body);
            prop_assert!(!reply.status.is_server_error(), "{} for {text}", reply.status);
            let after = app.row_counts().await;
            if reply.status.is_success() {
                prop_assert_eq!(reply.status, StatusCode::CREATED);
                prop_assert_eq!(after[0], before[0] + 1, "an accepted spec adds one sweep");
            } else {
                prop_assert!(reply.status.is_client_error(), "{} for {text}", reply.status);
                let error = reply.json();
                prop_assert!(error["error"].as_str().is_some_and(|e| !e.is_empty()), "{error} for {text}");
                prop_assert!(error["field"].is_string(), "{error} for {text}");
                prop_assert_eq!(&after, &before, "a refused spec changed the database: {}", text);
            }
            Ok::<(), TestCaseError>(())
        })
    });
    let elapsed = start.elapsed().as_secs_f64();
    let tally = tally.into_inner();
    let tried: usize = tally.values().sum();
    let accepted: usize = tally.iter().filter(|((_, s), _)| *s < 300).map(|(_, n)| n).sum();
    let mut by_kind: BTreeMap<&str, (usize, usize)> = BTreeMap::new();
    let mut by_status: BTreeMap<u16, usize> = BTreeMap::new();
    for ((kind, status), n) in &tally {
        let k = by_kind.entry(kind).or_default();
        k.0 += n;
        if *status < 300 {
            k.1 += n;
        }
        *by_status.entry(*status).or_default() += n;
    }
    println!(
        "measured: {tried} specs tried, {accepted} accepted, {} refused ({}), in {elapsed:.1} s; \
         by status {by_status:?}; by kind (tried, accepted) {by_kind:?}; database after: {:?} rows",
        tried - accepted,
        if outcome.is_ok() { "no panic, no 5xx, every refusal wrote nothing" } else { "FAILED, see below" },
        rt.block_on(app.row_counts())
    );
    if let Err(e) = outcome {
        panic!("{e}");
    }
    assert!(tried >= cases as usize);
    assert!(accepted > 0 && accepted < tried, "the cases should include both acceptances and refusals");
}
