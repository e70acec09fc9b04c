//! `hikd kinematics` against Pinocchio's reference data: every file of
//! ../shared/vectors/kinematics/ (TALOS 32 DoF, Panda with a mimic finger, UR5) and the
//! project's own reference files in tests/data (a mixed-joint robot with continuous, prismatic,
//! general-axis and mimic joints; the embedded robots, one with a floating base). Placements,
//! points and Jacobians within 1e-10.

use std::path::Path;

use serde_json::Value;

const TOL: f64 = 1e-10;

fn rows(v: &Value) -> Vec<Vec<f64>> {
    v.as_array()
        .expect("rows")
        .iter()
        .map(|r| r.as_array().expect("row").iter().map(|x| x.as_f64().expect("number")).collect())
        .collect()
}

fn vec3(v: &Value) -> Vec<f64> {
    v.as_array().expect("vector").iter().map(|x| x.as_f64().expect("number")).collect()
}

fn max_diff(a: &[Vec<f64>], b: &[Vec<f64>], what: &str) -> f64 {
    assert_eq!(a.len(), b.len(), "{what}: row count");
    let mut m = 0.0_f64;
    for (ra, rb) in a.iter().zip(b) {
        assert_eq!(ra.len(), rb.len(), "{what}: column count");
        for (x, y) in ra.iter().zip(rb) {
            m = m.max((x - y).abs());
        }
    }
    m
}

/// Runs hikd on `file` and compares; returns (max placement error, max Jacobian error, checks).
fn check(file: &Path, robots_dir: &Path) -> (f64, f64, usize) {
    let out = hik_tests::run_hikd([
        "kinematics".as_ref(),
        file.as_os_str(),
        "--robots-dir".as_ref(),
        robots_dir.as_os_str(),
    ]);
    assert!(
        out.status.success(),
        "hikd kinematics {} failed: {}",
        file.display(),
        String::from_utf8_lossy(&out.stderr)
    );
    let got: Value = serde_json::from_slice(&out.stdout).expect("hikd prints JSON");
    assert_eq!(got["schema"], "hik.kinematics.result.v1");
    let reference: Value =
        serde_json::from_str(&std::fs::read_to_string(file).expect("read reference"))
            .expect("JSON");
    let rs = reference["samples"].as_array().expect("samples");
    let gs = got["samples"].as_array().expect("samples");
    assert_eq!(rs.len(), gs.len(), "{}: one result per sample", file.display());
    let (mut et, mut ej, mut n) = (0.0_f64, 0.0_f64, 0);
    for (i, (r, g)) in rs.iter().zip(gs).enumerate() {
        for (link, t) in r["link_placements"].as_object().expect("placements") {
            let gt = &g["link_placements"][link];
            assert!(!gt.is_null(), "{}: sample {i}: no placement for link {link}", file.display());
            et = et.max(max_diff(&rows(t), &rows(gt), link));
            n += 1;
        }
        let rp = r["point_jacobians"].as_array().expect("points");
        let gp = g["point_jacobians"].as_array().expect("points");
        assert_eq!(rp.len(), gp.len());
        for (a, b) in rp.iter().zip(gp) {
            assert_eq!(a["link"], b["link"]);
            ej = ej.max(max_diff(&rows(&a["jacobian"]), &rows(&b["jacobian"]), "jacobian"));
            ej = ej.max(max_diff(&[vec3(&a["point_world"])], &[vec3(&b["point_world"])], "point"));
            n += 1;
        }
    }
    (et, ej, n)
}

#[test]
fn shared_reference_vectors() {
    let Some(shared) = hik_tests::shared_or_skip("shared_reference_vectors") else { return };
    let dir = shared.join("vectors/kinematics");
    let robots = shared.join("robots/example-robot-data");
    let mut files: Vec<_> = std::fs::read_dir(&dir)
        .expect("vectors/kinematics")
        .map(|e| e.expect("entry").path())
        .filter(|p| p.extension().is_some_and(|e| e == "json"))
        .collect();
    files.sort();
    assert!(files.len() >= 3, "expected the TALOS, Panda and UR5 files in {}", dir.display());
    for f in &files {
        let (et, ej, n) = check(f, &robots);
        eprintln!("{}: {n} checks, placement error {et:.2e}, Jacobian error {ej:.2e}", f.display());
        assert!(et <= TOL && ej <= TOL, "{}: errors {et:e} / {ej:e} exceed {TOL:e}", f.display());
    }
}

#[test]
fn project_reference_files() {
    // Made with ../shared/oracle/gen_kinematics.py (Pinocchio 4.1); see tests/data/README.md.
    let root = hik_tests::repo_root();
    let cases = [
        ("tests/data/kin_mixed_joints.json", "tests/data"),
        ("tests/data/kin_reem_like_ff.json", "config/robots"),
        ("tests/data/kin_arm7.json", "config/robots"),
    ];
    for (f, robots) in cases {
        let (et, ej, n) = check(&root.join(f), &root.join(robots));
        eprintln!("{f}: {n} checks, placement error {et:.2e}, Jacobian error {ej:.2e}");
        assert!(et <= TOL && ej <= TOL, "{f}: errors {et:e} / {ej:e} exceed {TOL:e}");
    }
}

#[test]
fn refuses_a_wrong_schema_with_a_clear_message() {
    let dir = hik_tests::TempDir::new("kin-schema");
    let f = dir.path().join("bad.json");
    std::fs::write(&f, r#"{"schema": "oracle.hqp.v1", "robot": {}}"#).expect("write");
    let out = hik_tests::run_hikd(["kinematics".as_ref(), f.as_os_str()]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("bad.json")
            && err.contains("$.schema")
            && err.contains("oracle.kinematics.v1"),
        "{err}"
    );
}
