//! A point's key: the sha256 of its normalized spec's canonical JSON and the solver version. The
//! server stores a point under its key (one key, one point, run once) and the studies of
//! `yieldsweep-tools` cache results under it. It lives here, in the crate both link, so that
//! neither links the other; the server's `key_fixture` test pins the keys of every example point.

use serde_json::Value;
use sha2::{Digest, Sha256};
use yieldsweep_core::spec::NormalizedSpec;
use yieldsweep_core::SOLVER_VERSION;

/// JSON with the keys of every object sorted and no whitespace: the form that is hashed.
pub fn canonical_json(value: &Value) -> String {
    // serde_json's map keeps insertion order only with its `preserve_order` feature; writing the
    // keys ourselves keeps the key stable whichever way a dependency sets that feature.
    fn write(v: &Value, out: &mut String) {
        match v {
            Value::Object(m) => {
                let mut keys: Vec<&String> = m.keys().collect();
                keys.sort();
                out.push('{');
                for (i, k) in keys.into_iter().enumerate() {
                    if i > 0 {
                        out.push(',');
                    }
                    out.push_str(&Value::String(k.clone()).to_string());
                    out.push(':');
                    write(&m[k], out);
                }
                out.push('}');
            }
            Value::Array(a) => {
                out.push('[');
                for (i, x) in a.iter().enumerate() {
                    if i > 0 {
                        out.push(',');
                    }
                    write(x, out);
                }
                out.push(']');
            }
            other => out.push_str(&other.to_string()),
        }
    }
    let mut out = String::new();
    write(value, &mut out);
    out
}

/// The point's key: sha256 of its canonical JSON and the solver version.
pub fn point_key(canonical: &str) -> String {
    let mut h = Sha256::new();
    h.update(canonical.as_bytes());
    h.update(b"\n");
    h.update(SOLVER_VERSION.as_bytes());
    h.finalize().iter().map(|b| format!("{b:02x}")).collect()
}

/// A normalized spec's canonical JSON and its key.
pub fn of(spec: &NormalizedSpec) -> (String, String) {
    let canonical = canonical_json(&serde_json::to_value(spec).expect("a point spec serialises"));
    let key = point_key(&canonical);
    (canonical, key)
}
