//! `hikd fit-capsules` on the TALOS upper body (every mesh vertex inside its link's capsules,
//! ratios against the PCA capsule reported) and `hikd collision-matrix` on the fitted TALOS
//! (with and without its SRDF) and on `builtin:reem-like` (deterministic; the embedded matrix
//! is what the command makes).

use std::path::Path;

use hik_daemon::collision::segment_points;
use hik_daemon::offline::meshes::link_points;

fn talos_urdf(shared: &Path) -> std::path::PathBuf {
    shared.join("robots/talos-upper-body/talos_description/urdf/talos_upper_body.urdf")
}

fn stderr(o: &std::process::Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

#[test]
fn fitted_talos_capsules_contain_every_vertex() {
    let Some(shared) = hik_tests::shared_or_skip("fitted_talos_capsules_contain_every_vertex")
    else {
        return;
    };
    let urdf = talos_urdf(&shared);
    let dir = hik_tests::TempDir::new("fit");
    let out = dir.path().join("caps.toml");
    let o = hik_tests::run_hikd([
        "fit-capsules".as_ref(),
        urdf.as_os_str(),
        "--out".as_ref(),
        out.as_os_str(),
        "--split".as_ref(),
        "torso_2_link".as_ref(),
    ]);
    assert!(o.status.success(), "fit-capsules: {}", stderr(&o));
    let text = std::fs::read_to_string(&out).expect("output");
    let cfg = hik_config::parse_str(&text, "caps.toml").expect("capsule entries parse as a config");
    let desc = hik_daemon::setup::read_urdf(&urdf).expect("URDF");
    let dir_urdf = urdf.parent().expect("dir");
    let mut links = 0;
    let mut vertices = 0;
    for (l, link) in desc.links.iter().enumerate() {
        if link.collisions.is_empty() {
            continue;
        }
        let caps: Vec<_> = cfg.robot.capsules.iter().filter(|c| c.link == link.name).collect();
        assert!(!caps.is_empty(), "no capsule for {}", link.name);
        assert!(
            text.contains(&format!("# {}: ratio", link.name)),
            "no ratio line for {}",
            link.name
        );
        for p in link_points(&desc, l, dir_urdf, &[]).expect("geometry") {
            let outside = caps
                .iter()
                .map(|c| {
                    let (a, b) = (c.a.into(), c.b.into());
                    segment_points(&a, &b, &p, &p).distance - c.radius
                })
                .fold(f64::INFINITY, f64::min);
            assert!(outside <= 1e-9, "{}: a vertex {outside:e} m outside its capsules", link.name);
            vertices += 1;
        }
        links += 1;
    }
    assert_eq!(links, 40, "TALOS upper body has 40 links with collision geometry");
    assert_eq!(cfg.robot.capsules.iter().filter(|c| c.link == "torso_2_link").count(), 2);
    // The table on stderr: fitted ratio next to the PCA one, never below 1.
    let table = stderr(&o);
    for line in table.lines().skip(1) {
        let f: Vec<&str> = line.split_whitespace().collect();
        let (r, pca): (f64, f64) = (f[1].parse().expect("ratio"), f[2].parse().expect("PCA"));
        assert!(r >= 1.0 && pca >= 1.0, "{line}");
    }
    eprintln!("{links} links, {vertices} vertices inside");
}

#[test]
fn collision_matrix_on_talos_with_and_without_its_srdf() {
    let Some(shared) = hik_tests::shared_or_skip("collision_matrix_on_talos") else {
        return;
    };
    let urdf = talos_urdf(&shared);
    let dir = hik_tests::TempDir::new("matrix");
    let caps = dir.path().join("caps.toml");
    let o = hik_tests::run_hikd([
        "fit-capsules".as_ref(),
        urdf.as_os_str(),
        "--out".as_ref(),
        caps.as_os_str(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let cfg = dir.path().join("talos.toml");
    std::fs::write(
        &cfg,
        format!(
            "[robot]\nurdf = \"{}\"\n\n{}",
            urdf.display(),
            std::fs::read_to_string(&caps).expect("caps")
        ),
    )
    .expect("write config");
    let srdf = shared.join("robots/talos-upper-body/talos_description/talos.srdf");
    let mut enabled = Vec::new();
    for with_srdf in [false, true] {
        let out = dir.path().join(format!("m{with_srdf}.toml"));
        let mut args: Vec<&std::ffi::OsStr> = vec![
            "collision-matrix".as_ref(),
            "--robot".as_ref(),
            cfg.as_os_str(),
            "--samples".as_ref(),
            "2000".as_ref(),
            "--out".as_ref(),
            out.as_os_str(),
        ];
        if with_srdf {
            args.extend(["--srdf".as_ref(), srdf.as_os_str()]);
        }
        let o = hik_tests::run_hikd(args);
        let report = stderr(&o);
        assert!(o.status.success(), "{report}");
        eprintln!("{report}");
        assert!(report.contains("40 links with capsules, 780 pairs"), "{report}");
        for reason in ["adjacent", "never"] {
            assert!(
                report.lines().any(|l| l.trim_start().starts_with(reason)),
                "no {reason}: {report}"
            );
        }
        if with_srdf {
            assert!(report.lines().any(|l| l.trim_start().starts_with("srdf")), "{report}");
            assert!(report.contains("naming links the model lacks"), "{report}");
        }
        let m = hik_config::CollisionMatrixFile::from_toml(
            &std::fs::read_to_string(&out).expect("matrix"),
            "m.toml",
        )
        .expect("parses");
        enabled.push(780 - m.exclude.len());
        // The configuration reads the matrix: check-config counts the pairs with rows.
        let with = dir.path().join(format!("talos_m{with_srdf}.toml"));
        let text = std::fs::read_to_string(&cfg).expect("cfg");
        let at = text.find("\n[[robot.capsules]]").expect("capsules");
        let text = format!(
            "{}\n[collision]\nmatrix = \"{}\"\n{}",
            &text[..at],
            out.file_name().and_then(|s| s.to_str()).expect("name"),
            &text[at..]
        );
        std::fs::write(&with, text).expect("write");
        let o = hik_tests::run_hikd(["check-config".as_ref(), with.as_os_str()]);
        assert!(o.status.success(), "{}", stderr(&o));
        let summary = String::from_utf8_lossy(&o.stdout);
        assert!(summary.contains("self-collision pairs with rows"), "{summary}");
    }
    assert!(enabled[1] <= enabled[0], "the SRDF can only remove pairs: {enabled:?}");
}

#[test]
fn reem_like_matrix_is_deterministic_and_the_embedded_one_is_current() {
    let dir = hik_tests::TempDir::new("matrix-reem");
    let mut texts = Vec::new();
    for k in 0..2 {
        let out = dir.path().join(format!("m{k}.toml"));
        let o = hik_tests::run_hikd([
            "collision-matrix".as_ref(),
            "--robot".as_ref(),
            "builtin:reem-like".as_ref(),
            "--samples".as_ref(),
            "10000".as_ref(),
            "--seed".as_ref(),
            "1".as_ref(),
            "--out".as_ref(),
            out.as_os_str(),
        ]);
        assert!(o.status.success(), "{}", stderr(&o));
        let report = stderr(&o);
        assert!(report.contains("9 links with capsules, 36 pairs"), "{report}");
        texts.push(std::fs::read_to_string(&out).expect("matrix"));
    }
    assert_eq!(texts[0], texts[1], "same seed, same matrix");
    let embedded = hik_config::builtin::default_robot()
        .file("reem-like.collision.toml")
        .expect("embedded matrix");
    assert_eq!(
        embedded, texts[0],
        "config/robots/reem-like.collision.toml is stale: regenerate it with the command in reem-like.toml"
    );
}

/// `--merge-into`: the fingers' geometry goes to the gripper base (at q = 0, in its frame),
/// the fingers get no capsule, and the merged capsule contains every finger vertex.
#[test]
fn merged_hand_capsule_contains_the_fingers() {
    let Some(shared) = hik_tests::shared_or_skip("merged_hand_capsule_contains_the_fingers") else {
        return;
    };
    use hik_config::file::MimicMode;
    use hik_daemon::model::{Kinematics, ModelSpec};
    let urdf = talos_urdf(&shared);
    let dir = hik_tests::TempDir::new("merge");
    let out = dir.path().join("caps.toml");
    let o = hik_tests::run_hikd([
        "fit-capsules".as_ref(),
        urdf.as_os_str(),
        "--out".as_ref(),
        out.as_os_str(),
        "--merge-into".as_ref(),
        "gripper_left_base_link".as_ref(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let cfg = hik_config::parse_str(&std::fs::read_to_string(&out).expect("out"), "caps.toml")
        .expect("parses");
    let desc = hik_daemon::setup::read_urdf(&urdf).expect("URDF");
    let mut kin = Kinematics::new(&desc, &ModelSpec::all_movable(&desc, MimicMode::Coupled, false));
    kin.update(&vec![0.0; kin.nq()]);
    let base = kin.link_id("gripper_left_base_link").expect("link");
    let base_pose = *kin.link_pose(base);
    let hand: Vec<_> =
        cfg.robot.capsules.iter().filter(|c| c.link == "gripper_left_base_link").collect();
    assert_eq!(hand.len(), 1);
    let (a, b, r) = (hand[0].a.into(), hand[0].b.into(), hand[0].radius);
    let mut fingers = 0;
    for (l, link) in desc.links.iter().enumerate() {
        if !link.name.starts_with("gripper_left_") || link.collisions.is_empty() {
            continue;
        }
        if link.name != "gripper_left_base_link" {
            assert!(
                cfg.robot.capsules.iter().all(|c| c.link != link.name),
                "{} kept a capsule",
                link.name
            );
            fingers += 1;
        }
        let pose = *kin.link_pose(kin.link_id(&link.name).expect("link"));
        let to_base = base_pose.inverse() * pose;
        for p in link_points(&desc, l, urdf.parent().expect("dir"), &[]).expect("geometry") {
            let q = to_base.transform_point(&p.into()).coords;
            let d = segment_points(&a, &b, &q, &q).distance - r;
            assert!(d <= 1e-9, "{}: vertex {d:e} m outside the hand capsule", link.name);
        }
    }
    assert_eq!(fingers, 7);
}

/// The generator on a floating-base configuration (q holds only the joints; the base is posed
/// apart): the same pairs as with a fixed base.
#[test]
fn collision_matrix_with_a_floating_base() {
    let dir = hik_tests::TempDir::new("matrix-floating");
    let text = hik_config::builtin::default_robot()
        .config
        .replace("[robot]\n", "[robot]\nfloating-base = true\n");
    let text = text.replace("matrix = \"reem-like.collision.toml\"\n", "");
    let cfg = dir.path().join("floating.toml");
    std::fs::write(&cfg, text).expect("write");
    let o = hik_tests::run_hikd([
        "collision-matrix".as_ref(),
        "--robot".as_ref(),
        cfg.as_os_str(),
        "--samples".as_ref(),
        "10000".as_ref(),
        "--seed".as_ref(),
        "1".as_ref(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let report = stderr(&o);
    assert!(report.contains("9 links with capsules, 36 pairs, 18 excluded"), "{report}");
}
