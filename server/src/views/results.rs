//! A sweep's results as a table, one row per point: CSV for papers and spreadsheets, JSON for
//! programs. Columns: `point_id, status, attempts, reused`, then every parameter of the
//! normalized point spec in its own column (`seed` among them; lists joined by `;`, the target
//! as `name=value` pairs), then `solver_version`, how the steady state was reached (`converged`,
//! `target_met`, `stopped`, `stop_chance`, `replicas`, and in the run's unit, strain or time,
//! `equilibration_strain`, `window_start_strain`, `run_strain`), each scalar observable `NAME`
//! with its standard error `NAME_err` and, for time averages, the correlation behind it
//! (`NAME_tau` in the run's unit, `NAME_n_eff`) and, for the monitored means, the systematic
//! error a run twice as long would show (`NAME_sys`, from the drift), and `warnings`, `error`.
//! Each of `NAME_err`, `NAME_tau`, `NAME_n_eff`, `NAME_sys` is a column only when some row has
//! it. Last, where each result came from (protocol's `Provenance`, as the worker sent it):
//! `git_commit`, `git_dirty` (the worker's sources differed from that commit), `build_profile`,
//! `opt_level`, `cpu_model`, `isa` (`avx512`, `avx2`, `baseline`: what the kernels ran), `host`,
//! `wall_seconds` (lease to result), `site_steps` (steps x sites x force evaluations per step x
//! replicas, the dry run's unit), `finished_at` (Unix ms, the worker's clock). Empty cells are
//! values that do not apply or are unknown (provenance: results from before workers sent it).

use axum::http::header;
use axum::response::{IntoResponse, Response};
use serde_json::{Map, Value};

use crate::http::error::ApiError;
use crate::store::status::PointStatus;
use crate::store::sweeps::summary;
use crate::AppState;

/// Column names and rows of the table, in order.
#[derive(Debug, Default)]
pub struct Table {
    pub columns: Vec<String>,
    pub rows: Vec<Vec<Value>>,
}

/// Adds `names` to `columns` keeping each name's place relative to its neighbours, so keys that
/// every spec serialises in declaration order stay in that order across models.
pub fn merge_columns(columns: &mut Vec<String>, names: impl Iterator<Item = String>) {
    let mut at = 0;
    for name in names {
        match columns.iter().position(|c| *c == name) {
            Some(i) => at = i + 1,
            None => {
                columns.insert(at, name);
                at += 1;
            }
        }
    }
}

/// The provenance columns, the fields of protocol's `Provenance` in order.
const PROVENANCE: [&str; 10] = [
    "git_commit",
    "git_dirty",
    "build_profile",
    "opt_level",
    "cpu_model",
    "isa",
    "host",
    "wall_seconds",
    "site_steps",
    "finished_at",
];

#[derive(Debug, sqlx::FromRow)]
struct ResultRow {
    id: i64,
    status: PointStatus,
    attempts: i64,
    reused: bool,
    spec_json: String,
    solver_version: String,
    result_json: Option<String>,
    last_error: Option<String>,
    provenance_json: Option<String>,
}

pub async fn table(state: &AppState, sweep_id: i64) -> Result<Table, ApiError> {
    summary(&state.db.read, sweep_id).await?;
    let rows: Vec<ResultRow> = sqlx::query_as(
        "SELECT p.id, p.status, p.attempts, sp.reused, p.spec_json, p.solver_version, p.result_json, p.last_error,
         p.provenance_json FROM sweep_points sp JOIN points p ON p.id = sp.point_id
         WHERE sp.sweep_id = ? ORDER BY sp.position",
    )
    .bind(sweep_id)
    .fetch_all(&state.db.read)
    .await?;
    let mut params: Vec<String> = Vec::new();
    let mut scalars: Vec<String> = Vec::new();
    // Scalars with an error in some row (many never have one: a count, a fraction, a peak).
    let mut errored: Vec<String> = Vec::new();
    // Scalars with a correlation time in some row, and the units of the rows' convergence.
    let mut correlated: Vec<String> = Vec::new();
    // And those with a systematic error.
    let mut systematic: Vec<String> = Vec::new();
    let mut units: Vec<String> = Vec::new();
    let mut parsed = Vec::with_capacity(rows.len());
    for ResultRow {
        id,
        status,
        attempts,
        reused,
        spec_json,
        solver_version,
        result_json,
        last_error,
        provenance_json,
    } in rows
    {
        let spec: Map<String, Value> = serde_json::from_str(&spec_json).map_err(anyhow::Error::from)?;
        // The stored spec is canonical (sorted keys); serialising the core's struct gives its
        // field order, which is the order of the columns.
        let point = crate::store::points::stored_spec(&spec_json)?;
        let text = serde_json::to_string(&point).map_err(anyhow::Error::from)?;
        merge_columns(&mut params, ordered_keys(&text).into_iter());
        let result: Value = match result_json {
            Some(r) => serde_json::from_str(&r).map_err(anyhow::Error::from)?,
            None => Value::Null,
        };
        merge_columns(&mut scalars, scalar_names(&result, None));
        merge_columns(&mut errored, scalar_names(&result, Some("error")));
        merge_columns(&mut correlated, scalar_names(&result, Some("tau")));
        merge_columns(&mut systematic, scalar_names(&result, Some("systematic")));
        if let Some(unit) = result["convergence"]["unit"].as_str().filter(|u| !units.iter().any(|x| x == u)) {
            units.push(unit.to_string());
        }
        let provenance: Value = match provenance_json {
            Some(p) => serde_json::from_str(&p).map_err(anyhow::Error::from)?,
            None => Value::Null,
        };
        parsed.push((id, status, attempts, reused, spec, solver_version, result, last_error, provenance));
    }
    let mut table = Table::default();
    table.columns.extend(["point_id", "status", "attempts", "reused"].map(String::from));
    table.columns.extend(params.iter().cloned());
    table
        .columns
        .extend(["solver_version", "converged", "target_met", "stopped", "stop_chance", "replicas"].map(String::from));
    for unit in &units {
        table.columns.extend(["equilibration", "window_start", "run"].map(|c| format!("{c}_{unit}")));
    }
    for s in &scalars {
        table.columns.push(s.clone());
        if errored.contains(s) {
            table.columns.push(format!("{s}_err"));
        }
        if correlated.contains(s) {
            table.columns.push(format!("{s}_tau"));
            table.columns.push(format!("{s}_n_eff"));
        }
        if systematic.contains(s) {
            table.columns.push(format!("{s}_sys"));
        }
    }
    table.columns.extend(["warnings", "error"].map(String::from));
    table.columns.extend(PROVENANCE.map(String::from));
    for (id, status, attempts, reused, spec, version, result, error, provenance) in parsed {
        let mut row: Vec<Value> = vec![id.into(), status.as_str().into(), attempts.into(), reused.into()];
        row.extend(params.iter().map(|p| spec.get(p).cloned().unwrap_or(Value::Null)));
        row.push(version.into());
        let c = &result["convergence"];
        row.extend(["converged", "target_met", "stopped", "stop_chance", "replicas"].map(|k| c[k].clone()));
        for unit in &units {
            let mine = c["unit"].as_str() == Some(unit.as_str());
            let cell = |v: &Value| if mine { v.clone() } else { Value::Null };
            row.extend([cell(&c["equilibration"]), cell(&c["window"][0]), cell(&c["run"])]);
        }
        for s in &scalars {
            let found = result["scalars"].as_array().and_then(|a| a.iter().find(|x| x["name"] == s.as_str()));
            let field = |k: &str| found.map_or(Value::Null, |x| x[k].clone());
            row.push(field("value"));
            if errored.contains(s) {
                row.push(field("error"));
            }
            if correlated.contains(s) {
                row.extend([field("tau"), field("n_eff")]);
            }
            if systematic.contains(s) {
                row.push(field("systematic"));
            }
        }
        let warnings: Vec<&str> =
            result["warnings"].as_array().into_iter().flatten().filter_map(Value::as_str).collect();
        row.push(if warnings.is_empty() { Value::Null } else { warnings.join("; ").into() });
        row.push(error.map_or(Value::Null, Value::from));
        row.extend(PROVENANCE.map(|k| provenance[k].clone()));
        table.rows.push(row);
    }
    Ok(table)
}

/// The names of a result's scalars, in order: all of them, or those that have `field`.
fn scalar_names<'a>(result: &'a Value, field: Option<&'a str>) -> impl Iterator<Item = String> + 'a {
    result["scalars"]
        .as_array()
        .into_iter()
        .flatten()
        .filter(move |s| field.is_none_or(|f| !s[f].is_null()))
        .filter_map(|s| s["name"].as_str().map(String::from))
}

/// Top-level keys of a JSON object text, in the order they appear.
fn ordered_keys(text: &str) -> Vec<String> {
    struct Keys(Vec<String>);
    impl<'de> serde::de::Visitor<'de> for Keys {
        type Value = Vec<String>;
        fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
            f.write_str("an object")
        }
        fn visit_map<A: serde::de::MapAccess<'de>>(mut self, mut map: A) -> Result<Self::Value, A::Error> {
            while let Some((k, _)) = map.next_entry::<String, serde::de::IgnoredAny>()? {
                self.0.push(k);
            }
            Ok(self.0)
        }
    }
    let mut de = serde_json::Deserializer::from_str(text);
    serde::Deserializer::deserialize_map(&mut de, Keys(Vec::new())).unwrap_or_default()
}

/// A cell of the CSV: numbers in Rust's shortest round-trip form, lists joined by `;`, text
/// that a spreadsheet would run as a formula quoted ([`inert`]).
fn cell(v: &Value) -> String {
    match v {
        Value::Null => String::new(),
        Value::String(s) => inert(s),
        Value::Array(a) => a.iter().map(cell).collect::<Vec<_>>().join(";"),
        Value::Object(o) => o.iter().map(|(k, v)| format!("{k}={}", cell(v))).collect::<Vec<_>>().join(";"),
        other => other.to_string(),
    }
}

/// Text as a spreadsheet shows it rather than runs it: a cell that starts with `=`, `+`, `-`,
/// `@`, a tab or a carriage return is a formula to Excel, LibreOffice and Sheets (a sweep named
/// `=HYPERLINK(...)`), so it gets a leading `'`, as OWASP's CSV injection advice has it. Text
/// that reads as a number (`-1.5`) is no formula and stays as it is.
fn inert(s: &str) -> String {
    let formula = s.starts_with(['=', '+', '-', '@', '\t', '\r']);
    if formula && s.parse::<f64>().is_err() {
        format!("'{s}")
    } else {
        s.to_string()
    }
}

/// The bytes of the sweep's `results.csv` (also the bundle's).
pub async fn results_csv(state: &AppState, sweep_id: i64) -> Result<Vec<u8>, ApiError> {
    csv_bytes(&table(state, sweep_id).await?)
}

/// The table as a CSV reply.
pub fn csv_response(table: &Table) -> Result<Response, ApiError> {
    Ok(([(header::CONTENT_TYPE, "text/csv; charset=utf-8")], csv_bytes(table)?).into_response())
}

/// The table as CSV: a header line of the columns, a line per row.
fn csv_bytes(table: &Table) -> Result<Vec<u8>, ApiError> {
    let mut w = csv::Writer::from_writer(Vec::new());
    w.write_record(&table.columns).map_err(anyhow::Error::from)?;
    for row in &table.rows {
        w.write_record(row.iter().map(cell)).map_err(anyhow::Error::from)?;
    }
    Ok(w.into_inner().map_err(|e| anyhow::anyhow!("{e}"))?)
}

/// The table's rows as objects keyed by column.
pub fn json_rows(table: Table) -> Vec<Value> {
    table.rows.into_iter().map(|row| Value::Object(table.columns.iter().cloned().zip(row).collect())).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn formula_cells_are_quoted_and_numbers_are_not() {
        use serde_json::json;
        assert_eq!(cell(&json!("=HYPERLINK(\"http://x\")")), "'=HYPERLINK(\"http://x\")");
        for s in ["+1+cmd", "-2+3", "@SUM(A1)", "\tx", "\rx"] {
            assert_eq!(cell(&json!(s)), format!("'{s}"), "{s:?}");
        }
        assert_eq!(cell(&json!(["=a", "b"])), "'=a;b");
        for s in ["-1.5", "-3e-2", "plain", "a=b"] {
            assert_eq!(cell(&json!(s)), s);
        }
        assert_eq!(cell(&json!(-0.25)), "-0.25");
    }

    #[test]
    fn the_provenance_columns_are_the_protocols_fields() {
        let made = yieldsweep_protocol::Provenance {
            git_commit: "c".into(),
            git_dirty: None,
            build_profile: "release".into(),
            opt_level: "3".into(),
            cpu_model: "cpu".into(),
            isa: "avx2".into(),
            host: "h".into(),
            wall_seconds: 1.0,
            site_steps: 1,
            finished_at: 1,
        };
        assert_eq!(ordered_keys(&serde_json::to_string(&made).unwrap()), PROVENANCE);
    }
}
