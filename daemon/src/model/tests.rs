//! Model tests: Jacobians against central finite differences of the forward kinematics on the
//! embedded robots and a mixed-joint robot (seeded), mimic coupling, the floating base, URDF
//! errors, subtrees.

use hik_config::file::MimicMode;
use nalgebra::{IsometryMatrix3, Matrix3, Matrix6xX, Rotation3, Translation3, Vector3};

use super::*;

const MIXED: &str = include_str!("../../../tests/data/mixed_joints.urdf");

/// The anchor problem's SplitMix64 (NOTES.md §4.1).
type Rng = crate::rng::SplitMix64;

fn random_q(kin: &Kinematics, rng: &mut Rng) -> Vec<f64> {
    kin.limits().iter().map(|l| rng.uniform(l.lower.max(-3.1), l.upper.min(3.1))).collect()
}

fn random_pose(rng: &mut Rng) -> IsometryMatrix3<f64> {
    let axis = Vector3::new(rng.uniform(-1.0, 1.0), rng.uniform(-1.0, 1.0), rng.uniform(-1.0, 1.0));
    IsometryMatrix3::from_parts(
        Translation3::new(rng.uniform(-1.0, 1.0), rng.uniform(-1.0, 1.0), rng.uniform(-1.0, 1.0)),
        Rotation3::new(axis * rng.uniform(0.0, 1.0)),
    )
}

/// Angular velocity ω with R(+h) ≈ exp(h ω×) R: the skew part of R₊ R₋ᵀ = exp(2h ω×) over 2h
/// (an acos-based log loses half the digits at angles of 1e-6).
fn omega(rp: &Matrix3<f64>, rm: &Matrix3<f64>, h: f64) -> Vector3<f64> {
    let m = rp * rm.transpose();
    Vector3::new(m[(2, 1)] - m[(1, 2)], m[(0, 2)] - m[(2, 0)], m[(1, 0)] - m[(0, 1)]) / (4.0 * h)
}

/// Central differences of every link point's position and link rotation, column by column,
/// against the analytic Jacobian. Returns the largest error, relative to the column's scale.
fn fd_error(
    kin: &mut Kinematics,
    q: &[f64],
    root: &IsometryMatrix3<f64>,
    pts: &[(LinkId, Vector3<f64>)],
) -> f64 {
    let h = 1e-6;
    let nv = kin.nv();
    let nb = if kin.floating_base() { 6 } else { 0 };
    let mut jac = Matrix6xX::zeros(nv);
    let mut worst = 0.0_f64;
    for &(link, p) in pts {
        kin.set_root_pose(root);
        assert_eq!(kin.update(q), KinStatus::Ok);
        kin.point_jacobian(link, &p, &mut jac);
        for c in 0..nv {
            let eval = |kin: &mut Kinematics, sign: f64| {
                if c < nb {
                    // Base twist in the root (base) frame: T_w_b · exp(±h e_c).
                    let mut tw = [0.0; 6];
                    tw[c] = sign * h;
                    let d = IsometryMatrix3::from_parts(
                        Translation3::new(tw[0], tw[1], tw[2]),
                        Rotation3::new(Vector3::new(tw[3], tw[4], tw[5])),
                    );
                    kin.set_root_pose(&(root * d));
                    kin.update(q);
                } else {
                    let mut qq = q.to_vec();
                    qq[c - nb] += sign * h;
                    kin.set_root_pose(root);
                    kin.update(&qq);
                }
                (kin.point_world(link, &p), *kin.link_pose(link).rotation.matrix())
            };
            let (pp, rp) = eval(kin, 1.0);
            let (pm, rm) = eval(kin, -1.0);
            let lin = (pp - pm) / (2.0 * h);
            let ang = omega(&rp, &rm, h);
            let col = jac.column(c);
            let scale = 1.0 + col.norm();
            for r in 0..3 {
                worst = worst.max((lin[r] - col[r]).abs() / scale);
                worst = worst.max((ang[r] - col[r + 3]).abs() / scale);
            }
        }
    }
    worst
}

fn all_link_points(kin: &Kinematics, rng: &mut Rng) -> Vec<(LinkId, Vector3<f64>)> {
    (0..kin.n_links())
        .map(|l| {
            (
                LinkId(l as u16),
                Vector3::new(
                    rng.uniform(-0.1, 0.1),
                    rng.uniform(-0.1, 0.1),
                    rng.uniform(-0.1, 0.1),
                ),
            )
        })
        .collect()
}

#[test]
fn jacobians_match_finite_differences_on_embedded_robots() {
    for name in ["reem-like", "arm7"] {
        let loaded = crate::fixtures::robot(name);
        let mut kin = loaded.kinematics;
        let mut rng = Rng::new(11);
        for _ in 0..20 {
            let q = random_q(&kin, &mut rng);
            let pts = all_link_points(&kin, &mut rng);
            let e = fd_error(&mut kin, &q, &IsometryMatrix3::identity(), &pts);
            // Central differences with h = 1e-6 are accurate to ~1e-9 here.
            assert!(e < 1e-7, "{name}: Jacobian vs finite differences {e:e}");
        }
    }
}

#[test]
fn jacobians_match_finite_differences_with_floating_base() {
    let loaded = crate::fixtures::robot("reem-like");
    let mut kin = Kinematics::new(
        &loaded.description,
        &ModelSpec::all_movable(&loaded.description, MimicMode::Coupled, true),
    );
    assert_eq!(kin.nv(), 24);
    let mut rng = Rng::new(5);
    for _ in 0..10 {
        let q = random_q(&kin, &mut rng);
        let root = random_pose(&mut rng);
        let pts = all_link_points(&kin, &mut rng);
        let e = fd_error(&mut kin, &q, &root, &pts);
        assert!(e < 1e-7, "floating base: Jacobian vs finite differences {e:e}");
    }
}

#[test]
fn mixed_joints_match_finite_differences_coupled_and_independent() {
    let desc = RobotDescription::from_str(MIXED, "mixed_joints.urdf").expect("parses");
    for mode in [MimicMode::Coupled, MimicMode::Independent] {
        let mut kin = Kinematics::new(&desc, &ModelSpec::all_movable(&desc, mode, false));
        let mut rng = Rng::new(3);
        for _ in 0..20 {
            let q = random_q(&kin, &mut rng);
            let pts = all_link_points(&kin, &mut rng);
            let e = fd_error(&mut kin, &q, &random_pose(&mut rng), &pts);
            assert!(e < 1e-7, "{mode:?}: {e:e}");
        }
    }
}

#[test]
fn coupled_mimic_equals_independent_model_with_consistent_positions() {
    // finger_b = -1.5 · finger_a + 0.1 (mixed_joints.urdf).
    let desc = RobotDescription::from_str(MIXED, "mixed_joints.urdf").expect("parses");
    let mut coupled =
        Kinematics::new(&desc, &ModelSpec::all_movable(&desc, MimicMode::Coupled, false));
    let mut indep =
        Kinematics::new(&desc, &ModelSpec::all_movable(&desc, MimicMode::Independent, false));
    assert_eq!(indep.nv(), coupled.nv() + 1);
    let ic = |k: &Kinematics, n: &str| k.joint_names().iter().position(|j| j == n).expect("joint");
    let (a_c, a_i, b_i) =
        (ic(&coupled, "finger_a"), ic(&indep, "finger_a"), ic(&indep, "finger_b"));
    let mut rng = Rng::new(9);
    let mut jc = Matrix6xX::zeros(coupled.nv());
    let mut ji = Matrix6xX::zeros(indep.nv());
    for _ in 0..20 {
        let qc = random_q(&coupled, &mut rng);
        let mut qi = vec![0.0; indep.nq()];
        for (k, name) in indep.joint_names().to_vec().iter().enumerate() {
            qi[k] = match coupled.joint_names().iter().position(|j| j == name) {
                Some(c) => qc[c],
                None => -1.5 * qc[a_c] + 0.1,
            };
        }
        coupled.update(&qc);
        indep.update(&qi);
        for l in 0..coupled.n_links() {
            let l = LinkId(l as u16);
            let d = coupled.link_pose(l).to_homogeneous() - indep.link_pose(l).to_homogeneous();
            assert!(d.amax() < 1e-14, "placement of {}", coupled.link_name(l));
        }
        let fb = coupled.link_id("fb").expect("fb");
        let p = Vector3::new(0.01, 0.02, 0.03);
        coupled.point_jacobian(fb, &p, &mut jc);
        indep.point_jacobian(fb, &p, &mut ji);
        let expect = ji.column(a_i) + ji.column(b_i) * -1.5;
        assert!((jc.column(a_c) - expect).amax() < 1e-14);
    }
}

#[test]
fn non_finite_positions_leave_the_poses_unchanged() {
    let loaded = crate::fixtures::robot("arm7");
    let mut kin = loaded.kinematics;
    let q = vec![0.3; kin.nq()];
    assert_eq!(kin.update(&q), KinStatus::Ok);
    let tool = kin.link_id("tool_link").expect("tool");
    let before = *kin.link_pose(tool);
    let mut bad = q.clone();
    bad[3] = f64::NAN;
    assert_eq!(kin.update(&bad), KinStatus::NonFinite);
    bad[3] = f64::INFINITY;
    assert_eq!(kin.update(&bad), KinStatus::NonFinite);
    assert_eq!(*kin.link_pose(tool), before);
}

#[test]
fn arm7_at_zero_is_a_vertical_column_of_known_height() {
    // Joint offsets 0.20 + 0.12 + 0.30 + 0.08 + 0.28 + 0.06 + 0.06 and the 0.10 tool, all along z.
    let loaded = crate::fixtures::robot("arm7");
    let mut kin = loaded.kinematics;
    kin.update(&[0.0; 7]);
    let t = kin.link_pose(kin.link_id("tool_link").expect("tool"));
    assert!((t.translation.vector - Vector3::new(0.0, 0.0, 1.20)).norm() < 1e-15);
}

fn urdf_err(text: &str) -> String {
    RobotDescription::from_str(text, "bad.urdf").expect_err("must be refused").to_string()
}

const TWO_LINKS: &str = r#"<robot name="r"><link name="a"/><link name="b"/>
  <joint name="j" type="revolute"><parent link="a"/><child link="b"/><axis xyz="0 0 1"/>
  <limit lower="-1" upper="1" velocity="1" effort="1"/></joint></robot>"#;

#[test]
fn urdf_errors_are_precise() {
    assert!(RobotDescription::from_str(TWO_LINKS, "ok.urdf").is_ok());
    let cases: &[(&str, &[&str])] = &[
        ("hello, world", &["bad.urdf", "not a URDF", "not XML"]),
        ("<html><body/></html>", &["bad.urdf", "no <robot> element"]),
        (&TWO_LINKS.replace(r#"<parent link="a"/>"#, r#"<parent link="zz"/>"#), &["joint \"j\"", "parent link \"zz\" does not exist"]),
        (&TWO_LINKS.replace(r#"<child link="b"/>"#, r#"<child link="zz"/>"#), &["child link \"zz\" does not exist"]),
        (&TWO_LINKS.replace(r#"<link name="b"/>"#, r#"<link name="b"/><link name="b"/>"#), &["duplicate link name \"b\""]),
        (
            &TWO_LINKS.replace("</robot>", r#"<joint name="j" type="fixed"><parent link="a"/><child link="b"/></joint></robot>"#),
            &["duplicate joint name \"j\""],
        ),
        (
            &TWO_LINKS.replace("</robot>", r#"<link name="c"/><joint name="k" type="fixed"><parent link="c"/><child link="b"/></joint></robot>"#),
            &["link \"b\" is the child of two joints", "\"j\"", "\"k\""],
        ),
        (
            &TWO_LINKS.replace("</robot>", r#"<joint name="k" type="fixed"><parent link="b"/><child link="a"/></joint></robot>"#),
            &["cycle through links", "a → b", "b → a"],
        ),
        (&TWO_LINKS.replace("</robot>", r#"<link name="c"/></robot>"#), &["2 root links (a, c)"]),
        (&TWO_LINKS.replace("revolute", "gearbox"), &["joint \"j\"", "type \"gearbox\" is not supported"]),
        (&TWO_LINKS.replace("revolute", "floating"), &["type \"floating\" is not supported"]),
        (&TWO_LINKS.replace("0 0 1", "0 0 0"), &["joint \"j\"", "axis", "no direction"]),
        (
            &TWO_LINKS.replace("</joint>", r#"<mimic joint="nope"/></joint>"#),
            &["joint \"j\" mimics \"nope\", which does not exist"],
        ),
        (&TWO_LINKS.replace(r#"<link name="b"/>"#, r#"<link name="b"><inertial><mass value="x"/></inertial></link>"#), &["invalid URDF"]),
    ];
    for (text, needles) in cases {
        let e = urdf_err(text);
        for n in *needles {
            assert!(e.contains(n), "error {e:?} should contain {n:?}");
        }
    }
}

#[test]
fn real_robot_file_elements_are_tolerated() {
    // gazebo, transmission, package:// meshes, visual, a mimic tag on a fixed joint.
    let d = RobotDescription::from_str(MIXED, "mixed_joints.urdf").expect("parses");
    assert_eq!(d.links.len(), 9);
    let fixed = &d.joints[d.joint_index("tool_fixed").expect("joint")];
    assert!(fixed.mimic.is_none(), "a mimic on a fixed joint is ignored");
    let fb = &d.joints[d.joint_index("finger_b").expect("joint")];
    assert_eq!(fb.mimic.as_ref().map(|m| (m.multiplier, m.offset)), Some((-1.5, 0.1)));
    // Depth-first: every joint's parent link comes before its child link.
    for j in &d.joints {
        assert!(j.parent_link < j.child_link);
    }
    // The base cylinder is read as a capsule along the collision origin's z axis.
    let f = d.facts();
    assert_eq!(f.links[0].cylinders.len(), 1);
    let c = f.links[0].cylinders[0];
    assert_eq!((c.a, c.b, c.radius), ([0.0, 0.0, 0.0], [0.0, 0.0, 0.1], 0.1));
}

#[test]
fn subtree_reindexes_and_lists_the_rest() {
    let loaded = crate::fixtures::robot("reem-like");
    let full = &loaded.description;
    let sub = full.subtree("arm_left_1_link").expect("link");
    assert_eq!(sub.links[0].name, "arm_left_1_link");
    assert_eq!(sub.links.len(), 8);
    assert_eq!(sub.joints.len(), 7);
    assert!(sub.excluded_links.iter().any(|l| l == "base_link"));
    assert!(sub.excluded_joints.iter().any(|j| j == "arm_left_1_joint"));
    assert!(
        sub.joints.iter().all(|j| j.parent_link < j.child_link && j.child_link < sub.links.len())
    );
    // The subtree's FK equals the full model's, seen from the new root.
    let mut kf = Kinematics::new(full, &ModelSpec::all_movable(full, MimicMode::Coupled, false));
    let mut ks = Kinematics::new(&sub, &ModelSpec::all_movable(&sub, MimicMode::Coupled, false));
    let mut rng = Rng::new(1);
    let qf = random_q(&kf, &mut rng);
    kf.update(&qf);
    let qs: Vec<f64> = ks
        .joint_names()
        .iter()
        .map(|n| qf[kf.joint_names().iter().position(|m| m == n).expect("joint")])
        .collect();
    let root = *kf.link_pose(kf.link_id("arm_left_1_link").expect("link"));
    ks.set_root_pose(&root);
    ks.update(&qs);
    let tool = "arm_left_tool_link";
    let d = kf.link_pose(kf.link_id(tool).expect("l")).to_homogeneous()
        - ks.link_pose(ks.link_id(tool).expect("l")).to_homogeneous();
    assert!(d.amax() < 1e-14);
    assert!(full.subtree("no_such_link").is_err());
}
