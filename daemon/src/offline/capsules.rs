//! `hikd capsules FILE.json`: the signed distance, witness points and normal of every capsule
//! pair of an `oracle.capsules.v1` file, as `hik.capsules.result.v1`.

use std::path::Path;

use nalgebra::Vector3;
use serde_json::{Value, json};

use super::{OfflineError, input_err as err};
use crate::collision::{Capsule, capsule_distance};

/// Input schema.
pub const INPUT_SCHEMA: &str = "oracle.capsules.v1";
/// Output schema.
pub const OUTPUT_SCHEMA: &str = "hik.capsules.result.v1";

fn vec3(file: &str, v: &Value, key: &str) -> Result<Vector3<f64>, OfflineError> {
    let a =
        v.as_array().filter(|a| a.len() == 3).ok_or_else(|| err(file, key, "not a 3-vector"))?;
    let c =
        |i: usize| a[i].as_f64().ok_or_else(|| err(file, format!("{key}[{i}]"), "not a number"));
    Ok(Vector3::new(c(0)?, c(1)?, c(2)?))
}

fn capsule(file: &str, v: &Value, key: &str) -> Result<Capsule, OfflineError> {
    let radius = v["radius"]
        .as_f64()
        .filter(|r| *r >= 0.0 && r.is_finite())
        .ok_or_else(|| err(file, format!("{key}.radius"), "not a radius ≥ 0"))?;
    Ok(Capsule::new(
        vec3(file, &v["a"], &format!("{key}.a"))?,
        vec3(file, &v["b"], &format!("{key}.b"))?,
        radius,
    ))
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
    if doc["schema"] != INPUT_SCHEMA {
        return Err(err(
            file,
            "$.schema",
            format!("expected \"{INPUT_SCHEMA}\", found {}", doc["schema"]),
        ));
    }
    let cases = doc["cases"].as_array().ok_or_else(|| err(file, "$.cases", "not an array"))?;
    let mut out = Vec::with_capacity(cases.len());
    for (i, c) in cases.iter().enumerate() {
        let key = format!("$.cases[{i}]");
        let c1 = capsule(file, &c["capsule1"], &format!("{key}.capsule1"))?;
        let c2 = capsule(file, &c["capsule2"], &format!("{key}.capsule2"))?;
        let p = capsule_distance(&c1, &c2, None);
        let v = |x: Vector3<f64>| json!([x.x, x.y, x.z]);
        out.push(json!({
            "id": c.get("id").cloned().unwrap_or(json!(i)),
            "signed_distance": p.distance,
            "witness1": v(p.witness1),
            "witness2": v(p.witness2),
            "normal": v(p.normal),
            "normal_measured": p.normal_measured,
        }));
    }
    Ok(json!({"schema": OUTPUT_SCHEMA, "cases": out}))
}
