//! `hikd solve-hqp` against the certified references of ../shared/vectors: the 140 random
//! hierarchies of hqp.json, the anchor problem and its variants, and the three 1000-problem
//! tracking sequences (solved in order, warm-started). Per level: slack norm, equality
//! residuals and inequality violations within 1e-7 (1 + |ref|); x within 1e-6 (1 + ‖x_ref‖).

use std::path::Path;

use hik_daemon::solver::problems::{Problem, Variant};
use hik_daemon::solver::{Hqp, Settings, SolveStatus};
use serde_json::Value;

fn nums(v: &Value) -> Vec<f64> {
    v.as_array().expect("array").iter().map(|x| x.as_f64().expect("number")).collect()
}

/// Compares; returns (problems compared, problems skipped as unverified).
fn compare(input: &Path, reference: &Value, only_verified: bool) -> (usize, usize) {
    let out = hik_tests::run_hikd(["solve-hqp".as_ref(), input.as_os_str()]);
    assert!(out.status.success(), "solve-hqp failed: {}", String::from_utf8_lossy(&out.stderr));
    let got: Value = serde_json::from_slice(&out.stdout).expect("JSON");
    assert_eq!(got["schema"], "hik.hqp.result.v1");
    let rp = reference["problems"].as_array().expect("problems");
    let gp = got["problems"].as_array().expect("problems");
    assert_eq!(rp.len(), gp.len());
    let (mut compared, mut skipped) = (0, 0);
    for (r, g) in rp.iter().zip(gp) {
        let id = &r["id"];
        assert_eq!(g["status"], "optimal", "problem {id}: status {}", g["status"]);
        if only_verified && r["verified"] == false {
            skipped += 1;
            continue;
        }
        compared += 1;
        let sol = &r["solution"];
        for (k, (rl, gl)) in sol["levels"]
            .as_array()
            .expect("levels")
            .iter()
            .zip(g["levels"].as_array().expect("levels"))
            .enumerate()
        {
            let (a, b) = (
                rl["slack_norm"].as_f64().expect("slack"),
                gl["slack_norm"].as_f64().expect("slack"),
            );
            assert!(
                (a - b).abs() <= 1e-7 * (1.0 + a.abs()),
                "problem {id} level {k}: slack {b} vs {a}"
            );
            for key in ["eq_residual", "ineq_violation"] {
                for (i, (a, b)) in nums(&rl[key]).iter().zip(nums(&gl[key])).enumerate() {
                    assert!(
                        (a - b).abs() <= 1e-7 * (1.0 + a.abs()),
                        "problem {id} level {k} {key}[{i}]: {b} vs {a}"
                    );
                }
            }
        }
        let (xr, xg) = (nums(&sol["x"]), nums(&g["x"]));
        let xn = xr.iter().map(|v| v * v).sum::<f64>().sqrt();
        let dx = xr.iter().zip(&xg).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
        assert!(dx <= 1e-6 * (1.0 + xn), "problem {id}: |dx| {dx:e} for |x| {xn}");
    }
    (compared, skipped)
}

fn read(p: &Path) -> Value {
    serde_json::from_str(&std::fs::read_to_string(p).expect("read")).expect("JSON")
}

#[test]
fn random_hierarchies() {
    let Some(shared) = hik_tests::shared_or_skip("random_hierarchies") else { return };
    let f = shared.join("vectors/hqp/hqp.json");
    let (n, _) = compare(&f, &read(&f), false);
    assert_eq!(n, 140);
}

#[test]
fn anchor_static_and_variants() {
    let Some(shared) = hik_tests::shared_or_skip("anchor_static_and_variants") else { return };
    let f = shared.join("vectors/anchor/anchor_static.json");
    let (n, _) = compare(&f, &read(&f), false);
    assert_eq!(n, 3);
}

/// The reference file's levels as the generator's levels (equality rows first, ±∞ for
/// `null` bounds).
fn levels_of(p: &Value) -> Problem {
    use hik_daemon::solver::problems::Level;
    let rows = |v: &Value| -> Vec<Vec<f64>> {
        v.as_array().map(|r| r.iter().map(nums).collect()).unwrap_or_default()
    };
    let bound = |v: &Value, inf: f64| -> Vec<f64> {
        v.as_array()
            .map(|r| r.iter().map(|x| x.as_f64().unwrap_or(inf)).collect())
            .unwrap_or_default()
    };
    let levels = p["levels"]
        .as_array()
        .expect("levels")
        .iter()
        .map(|l| {
            let mut a = rows(&l["eq"]["A"]);
            let b = bound(&l["eq"]["b"], f64::NAN);
            let (mut lo, mut hi) = (b.clone(), b);
            a.extend(rows(&l["ineq"]["A"]));
            lo.extend(bound(&l["ineq"]["lo"], f64::NEG_INFINITY));
            hi.extend(bound(&l["ineq"]["hi"], f64::INFINITY));
            Level { a, lo, hi }
        })
        .collect();
    Problem { n: p["n"].as_u64().expect("n") as usize, levels }
}

fn unpack(xz: &Path) -> Vec<u8> {
    let out =
        std::process::Command::new("xz").arg("-dc").arg(xz).output().expect("run xz (xz-utils)");
    assert!(out.status.success(), "xz -dc {}", xz.display());
    out.stdout
}

#[test]
fn the_generator_reproduces_the_anchor_files_bit_for_bit() {
    let Some(shared) = hik_tests::shared_or_skip("the_generator_reproduces_the_anchor_files")
    else {
        return;
    };
    let stat = read(&shared.join("vectors/anchor/anchor_static.json"));
    for (i, v) in Variant::ALL.into_iter().enumerate() {
        let p0 = Problem::anchor(v);
        assert_eq!(p0, levels_of(&stat["problems"][i]), "static {}", v.name());
        let name = match v {
            Variant::Base => "anchor_tracking".to_string(),
            _ => format!("anchor_tracking_{}", v.name()),
        };
        let seq: Value =
            serde_json::from_slice(&unpack(&shared.join(format!("vectors/anchor/{name}.json.xz"))))
                .expect("JSON");
        let ps = seq["problems"].as_array().expect("problems");
        assert_eq!(ps.len(), 1000);
        for (t, p) in ps.iter().enumerate() {
            assert_eq!(p0.anchor_tracking(t), levels_of(p), "{name} t = {t}");
        }
    }
}

#[test]
fn tracking_sequences_warm_started() {
    let Some(shared) = hik_tests::shared_or_skip("tracking_sequences_warm_started") else { return };
    let dir = hik_tests::TempDir::new("tracking");
    for name in ["anchor_tracking", "anchor_tracking_conflict", "anchor_tracking_escale4"] {
        let text = unpack(&shared.join(format!("vectors/anchor/{name}.json.xz")));
        let plain = dir.path().join(format!("{name}.json"));
        std::fs::write(&plain, &text).expect("write");
        let reference: Value = serde_json::from_slice(&text).expect("JSON");
        assert_eq!(reference["sequence"], true);
        // Every problem must be solved to optimality; the references the oracle could not
        // certify (86 ill-conditioned ones of the conflict sequence) are not compared.
        let (n, skipped) = compare(&plain, &reference, true);
        eprintln!("{name}: {n} compared, {skipped} unverified references skipped");
        assert_eq!(n + skipped, 1000);
    }
}

/// Every problem of the three sequences solved from an empty active set (soth's cold start
/// cycles on 4 and 47 of them, among them conflict t = 386 and escale4 t = 85), through the
/// library with the generator's data, against the references; and the same solves with a
/// fresh decomposition after every change instead of the updates, which must agree.
#[test]
fn tracking_sequences_cold_started_including_the_soth_failures() {
    let Some(shared) = hik_tests::shared_or_skip("tracking_sequences_cold_started") else {
        return;
    };
    for v in Variant::ALL {
        let name = match v {
            Variant::Base => "anchor_tracking".to_string(),
            _ => format!("anchor_tracking_{}", v.name()),
        };
        let text = unpack(&shared.join(format!("vectors/anchor/{name}.json.xz")));
        let reference: Value = serde_json::from_slice(&text).expect("JSON");
        let refs = reference["problems"].as_array().expect("problems");
        let p0 = Problem::anchor(v);
        let mut h = Hqp::new(p0.capacity(), Settings::exact()).expect("capacity");
        let mut fresh = Hqp::new(p0.capacity(), Settings::exact()).expect("capacity");
        fresh.set_always_decompose(true);
        let mut compared = 0;
        for (t, r) in refs.iter().enumerate() {
            let p = p0.anchor_tracking(t);
            p.load(&mut h).expect("shape");
            h.reset_active_set();
            assert_eq!(h.solve(), SolveStatus::Optimal, "{name} t = {t}");
            p.load(&mut fresh).expect("shape");
            fresh.reset_active_set();
            assert_eq!(fresh.solve(), SolveStatus::Optimal, "{name} t = {t} (fresh)");
            let xn = 1.0 + h.x().iter().map(|v| v * v).sum::<f64>().sqrt();
            let du = h.x().iter().zip(fresh.x()).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
            assert!(du <= 1e-6 * xn, "{name} t = {t}: updates vs fresh |dx| {du:e}");
            if r["verified"] == false {
                continue;
            }
            compared += 1;
            let sol = &r["solution"];
            for (k, rl) in sol["levels"].as_array().expect("levels").iter().enumerate() {
                let a = rl["slack_norm"].as_f64().expect("slack");
                let b = h.slack_norm(k);
                assert!(
                    (a - b).abs() <= 1e-7 * (1.0 + a.abs()),
                    "{name} t = {t} level {k}: {b} vs {a}"
                );
            }
            let xr = nums(&sol["x"]);
            let xn = xr.iter().map(|v| v * v).sum::<f64>().sqrt();
            let dx = xr.iter().zip(h.x()).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
            assert!(dx <= 1e-6 * (1.0 + xn), "{name} t = {t}: |dx| {dx:e}");
            if (v, t) == (Variant::Escale4, 85) {
                // The regression case of NOTES §4.1: cascade residuals 0 / 0 / 8.8340.
                assert!((h.slack_norm(3) - 8.8340).abs() < 1e-4, "{}", h.slack_norm(3));
            }
        }
        eprintln!("{name}: 1000 cold solves optimal, {compared} compared");
    }
}

#[test]
fn refuses_a_wrong_schema() {
    let dir = hik_tests::TempDir::new("hqp-schema");
    let f = dir.path().join("k.json");
    std::fs::write(&f, r#"{"schema": "oracle.kinematics.v1"}"#).expect("write");
    let out = hik_tests::run_hikd(["solve-hqp".as_ref(), f.as_os_str()]);
    assert!(!out.status.success());
    let e = String::from_utf8_lossy(&out.stderr);
    assert!(e.contains("k.json") && e.contains("$.schema") && e.contains("oracle.hqp.v1"), "{e}");
}
