//! `hikd capsules` against ../shared/vectors/capsules/capsules.json (exact rational reference,
//! 605 pairs in 21 categories): signed distance within 1e-12 (1 + scale) on every case (scale =
//! largest coordinate), witness points within 1e-9 (1 + scale) where comparable, and always
//! |witness2 − witness1| = |D|, the witnesses on their capsules' surfaces, a unit normal (the
//! reference's where it is defined, perpendicular to both segments where it is not).

use serde_json::Value;

fn v3(v: &Value) -> [f64; 3] {
    let a = v.as_array().expect("3-vector");
    [a[0].as_f64().expect("x"), a[1].as_f64().expect("y"), a[2].as_f64().expect("z")]
}

fn sub(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

fn norm(a: [f64; 3]) -> f64 {
    dot(a, a).sqrt()
}

/// Distance of p to segment [a, b].
fn to_segment(p: [f64; 3], a: [f64; 3], b: [f64; 3]) -> f64 {
    let d = sub(b, a);
    let dd = dot(d, d);
    let t = if dd > 0.0 { (dot(sub(p, a), d) / dd).clamp(0.0, 1.0) } else { 0.0 };
    norm(sub(p, [a[0] + t * d[0], a[1] + t * d[1], a[2] + t * d[2]]))
}

#[test]
fn capsule_pairs_match_the_exact_reference() {
    let Some(shared) = hik_tests::shared_or_skip("capsule_pairs_match_the_exact_reference") else {
        return;
    };
    let input = shared.join("vectors/capsules/capsules.json");
    let out = hik_tests::run_hikd(["capsules".as_ref(), input.as_os_str()]);
    assert!(out.status.success(), "hikd capsules: {}", String::from_utf8_lossy(&out.stderr));
    let got: Value = serde_json::from_slice(&out.stdout).expect("JSON");
    assert_eq!(got["schema"], "hik.capsules.result.v1");
    let reference: Value =
        serde_json::from_str(&std::fs::read_to_string(&input).expect("read")).expect("JSON");
    let rc = reference["cases"].as_array().expect("cases");
    let gc = got["cases"].as_array().expect("cases");
    assert_eq!(rc.len(), gc.len());
    let (mut comparable, mut undefined) = (0, 0);
    for (r, g) in rc.iter().zip(gc) {
        let id = &r["id"];
        let cat = r["category"].as_str().unwrap_or("?");
        assert_eq!(&g["id"], id);
        let caps: Vec<([f64; 3], [f64; 3], f64)> = ["capsule1", "capsule2"]
            .iter()
            .map(|k| (v3(&r[k]["a"]), v3(&r[k]["b"]), r[k]["radius"].as_f64().expect("r")))
            .collect();
        let scale = caps
            .iter()
            .flat_map(|(a, b, _)| a.iter().chain(b.iter()).map(|v| v.abs()))
            .fold(0.0, f64::max);
        let rr = &r["reference"];
        let (dr, dg) =
            (rr["signed_distance"].as_f64().expect("D"), g["signed_distance"].as_f64().expect("D"));
        assert!(
            (dr - dg).abs() <= 1e-12 * (1.0 + scale),
            "case {id} ({cat}): signed distance {dg} vs {dr}"
        );
        let (w1, w2, n) = (v3(&g["witness1"]), v3(&g["witness2"]), v3(&g["normal"]));
        let wd = norm(sub(w2, w1));
        assert!(
            (wd - dg.abs()).abs() <= 1e-12 * (1.0 + scale),
            "case {id} ({cat}): |w2 − w1| {wd} vs |D| {dg}"
        );
        assert!((norm(n) - 1.0).abs() < 1e-12, "case {id}: normal not unit");
        // Witnesses on the surfaces: at distance r from their segment (inside for a sphere
        // point that coincides with the centre is impossible: r > 0 puts it on the surface).
        for (w, (a, b, rad)) in [(w1, caps[0]), (w2, caps[1])] {
            let e = (to_segment(w, a, b) - rad).abs();
            assert!(
                e <= 1e-9 * (1.0 + scale),
                "case {id} ({cat}): witness off its surface by {e:e}"
            );
        }
        if rr["witness_comparable"] == true {
            comparable += 1;
            for k in ["witness1", "witness2"] {
                let e = norm(sub(v3(&g[k]), v3(&rr[k])));
                assert!(e <= 1e-9 * (1.0 + scale), "case {id} ({cat}): {k} off by {e:e}");
            }
        }
        if rr["normal_defined"] == true {
            let e = norm(sub(n, v3(&rr["normal"])));
            assert!(e <= 1e-9 * (1.0 + scale), "case {id} ({cat}): normal off by {e:e}");
        } else {
            undefined += 1;
            for (a, b, _) in &caps {
                let d = sub(*b, *a);
                let l = norm(d);
                if l > 0.0 {
                    assert!(
                        dot(n, d).abs() <= 1e-9 * l,
                        "case {id} ({cat}): normal not perpendicular"
                    );
                }
            }
        }
    }
    eprintln!(
        "{} cases, {comparable} with comparable witnesses, {undefined} undefined normals",
        rc.len()
    );
}
