//! `hikd solve-hqp FILE.json`: solve every problem of an `oracle.hqp.v1` file and print
//! `hik.hqp.result.v1`. A file with `"sequence": true` is solved in file order, each problem
//! warm-started from the previous one; otherwise every problem starts cold.

use std::path::Path;
use std::time::Instant;

use serde_json::{Value, json};

use super::{OfflineError, input_err as err};
use crate::solver::{Capacity, Hqp, RowState, Settings};

/// Input schema.
pub const INPUT_SCHEMA: &str = "oracle.hqp.v1";
/// Output schema.
pub const OUTPUT_SCHEMA: &str = "hik.hqp.result.v1";

/// One level as read: equality rows then inequality rows.
struct Level {
    eq_a: Vec<Vec<f64>>,
    eq_b: Vec<f64>,
    in_a: Vec<Vec<f64>>,
    lo: Vec<f64>,
    hi: Vec<f64>,
}

/// One problem as read.
struct Problem {
    id: Value,
    n: usize,
    levels: Vec<Level>,
}

fn rows(file: &str, v: &Value, key: &str, n: usize) -> Result<Vec<Vec<f64>>, OfflineError> {
    let arr = v.as_array().ok_or_else(|| err(file, key, "not an array of rows"))?;
    arr.iter()
        .enumerate()
        .map(|(i, r)| {
            let r = r.as_array().ok_or_else(|| err(file, format!("{key}[{i}]"), "not a row"))?;
            if r.len() != n {
                return Err(err(
                    file,
                    format!("{key}[{i}]"),
                    format!("{} entries, n = {n}", r.len()),
                ));
            }
            r.iter()
                .enumerate()
                .map(|(c, x)| {
                    x.as_f64().ok_or_else(|| err(file, format!("{key}[{i}][{c}]"), "not a number"))
                })
                .collect()
        })
        .collect()
}

fn bounds(file: &str, v: &Value, key: &str, m: usize, inf: f64) -> Result<Vec<f64>, OfflineError> {
    let arr = v.as_array().ok_or_else(|| err(file, key, "not an array"))?;
    if arr.len() != m {
        return Err(err(file, key, format!("{} entries for {m} rows", arr.len())));
    }
    arr.iter()
        .enumerate()
        .map(|(i, x)| match x {
            Value::Null => Ok(inf),
            _ => x.as_f64().ok_or_else(|| err(file, format!("{key}[{i}]"), "not a number or null")),
        })
        .collect()
}

fn parse(file: &str, doc: &Value) -> Result<(bool, Vec<Problem>), OfflineError> {
    let schema = doc.get("schema").and_then(Value::as_str).unwrap_or("");
    if schema != INPUT_SCHEMA {
        return Err(err(file, "$.schema", format!("\"{schema}\", expected \"{INPUT_SCHEMA}\"")));
    }
    let sequence = doc.get("sequence").and_then(Value::as_bool).unwrap_or(false);
    let probs = doc
        .get("problems")
        .and_then(Value::as_array)
        .ok_or_else(|| err(file, "$.problems", "missing"))?;
    let mut out = Vec::with_capacity(probs.len());
    for (pi, p) in probs.iter().enumerate() {
        let path = format!("$.problems[{pi}]");
        let n = p
            .get("n")
            .and_then(Value::as_u64)
            .ok_or_else(|| err(file, format!("{path}.n"), "missing"))? as usize;
        if n == 0 {
            return Err(err(file, format!("{path}.n"), "must be at least 1"));
        }
        let lv = p
            .get("levels")
            .and_then(Value::as_array)
            .ok_or_else(|| err(file, format!("{path}.levels"), "missing"))?;
        let mut levels = Vec::with_capacity(lv.len());
        for (k, l) in lv.iter().enumerate() {
            let lp = format!("{path}.levels[{k}]");
            let eq = &l["eq"];
            let ineq = &l["ineq"];
            let eq_a = rows(file, &eq["A"], &format!("{lp}.eq.A"), n)?;
            let eq_b = bounds(file, &eq["b"], &format!("{lp}.eq.b"), eq_a.len(), f64::NAN)?;
            let in_a = rows(file, &ineq["A"], &format!("{lp}.ineq.A"), n)?;
            let lo =
                bounds(file, &ineq["lo"], &format!("{lp}.ineq.lo"), in_a.len(), f64::NEG_INFINITY)?;
            let hi =
                bounds(file, &ineq["hi"], &format!("{lp}.ineq.hi"), in_a.len(), f64::INFINITY)?;
            levels.push(Level { eq_a, eq_b, in_a, lo, hi });
        }
        out.push(Problem { id: p.get("id").cloned().unwrap_or(json!(pi)), n, levels });
    }
    Ok((sequence, out))
}

/// Run the command on a file.
///
/// # Errors
/// Unreadable or ill-formed input.
pub fn run(path: &Path) -> Result<Value, OfflineError> {
    let (text, file) = super::read_input(path)?;
    run_str(&text, &file)
}

/// As [`run`], on JSON text.
///
/// # Errors
/// See [`run`].
pub fn run_str(text: &str, file: &str) -> Result<Value, OfflineError> {
    let doc = super::json_doc(text, file)?;
    let (sequence, problems) = parse(file, &doc)?;
    let cap = Capacity {
        vars: problems.iter().map(|p| p.n).max().unwrap_or(1),
        levels: problems.iter().map(|p| p.levels.len()).max().unwrap_or(1).max(1),
        rows: problems
            .iter()
            .map(|p| p.levels.iter().map(|l| l.eq_a.len() + l.in_a.len()).sum::<usize>())
            .max()
            .unwrap_or(1)
            .max(1),
    };
    let mut hqp = Hqp::new(cap, Settings::exact()).map_err(|e| err(file, "$", e.to_string()))?;
    let mut shape = Vec::with_capacity(cap.levels);
    let mut results = Vec::with_capacity(problems.len());
    for (pi, p) in problems.iter().enumerate() {
        shape.clear();
        shape.extend(p.levels.iter().map(|l| l.eq_a.len() + l.in_a.len()));
        hqp.set_shape(p.n, &shape)
            .map_err(|e| err(file, format!("$.problems[{pi}]"), e.to_string()))?;
        let mut j = 0;
        for l in &p.levels {
            for (a, &b) in l.eq_a.iter().zip(&l.eq_b) {
                hqp.set_row(j, a, b, b);
                j += 1;
            }
            for ((a, &lo), &hi) in l.in_a.iter().zip(&l.lo).zip(&l.hi) {
                hqp.set_row(j, a, lo, hi);
                j += 1;
            }
        }
        if !sequence {
            hqp.reset_active_set();
        }
        let t0 = Instant::now();
        let status = hqp.solve();
        let solve_us = t0.elapsed().as_secs_f64() * 1e6;
        let mut levels = Vec::with_capacity(p.levels.len());
        let mut j = 0;
        for (k, l) in p.levels.iter().enumerate() {
            let first = j;
            let eq: Vec<f64> =
                (0..l.eq_a.len()).map(|i| hqp.row_value(j + i) - l.eq_b[i]).collect();
            j += l.eq_a.len();
            let iv: Vec<f64> = (0..l.in_a.len()).map(|i| hqp.violation(j + i)).collect();
            j += l.in_a.len();
            let slack = (eq.iter().chain(&iv).map(|v| v * v).sum::<f64>()).sqrt();
            // Active inequality rows of the level: (index among its inequality rows, side).
            let active: Vec<Value> = (0..l.in_a.len())
                .filter_map(|i| match hqp.row_state(first + l.eq_a.len() + i) {
                    RowState::Lower => Some(json!([i, "lo"])),
                    RowState::Upper => Some(json!([i, "hi"])),
                    _ => None,
                })
                .collect();
            levels.push(json!({
                "slack_norm": slack,
                "eq_residual": eq,
                "ineq_violation": iv,
                "rank": hqp.rank(k),
                "active": active,
            }));
        }
        results.push(json!({
            "id": p.id,
            "status": status.as_str(),
            "x": hqp.x(),
            "levels": levels,
            "iterations": hqp.iterations(),
            "changes": hqp.changes(),
            "solve_us": solve_us,
        }));
    }
    Ok(json!({"schema": OUTPUT_SCHEMA, "problems": results}))
}
