//! `hikd kinematics FILE.json --robots-dir DIR`: forward kinematics and point Jacobians for
//! every sample of an `oracle.kinematics.v1` file, printed as `hik.kinematics.result.v1`.
//!
//! The model is built from the file's own description: its URDF (relative to DIR), its root
//! joint (`fixed` or `free_flyer`), q in `q_names` order (continuous joints as cos/sin pairs,
//! a free flyer as position + quaternion xyzw) and Jacobian columns in `v_names` order. Mimic
//! joints are independent variables with their own column, as the file defines them.

use std::path::Path;

use hik_config::file::MimicMode;
use hik_config::resolved::JointLimits;
use nalgebra::{IsometryMatrix3, Matrix6xX, Quaternion, Translation3, UnitQuaternion, Vector3};
use serde_json::{Map, Value, json};

use super::OfflineError;
use crate::model::{Kinematics, ModelSpec};

/// Input schema this command reads.
pub const INPUT_SCHEMA: &str = "oracle.kinematics.v1";
/// Output schema this command writes.
pub const OUTPUT_SCHEMA: &str = "hik.kinematics.result.v1";

struct Ctx<'a> {
    file: &'a str,
}

impl Ctx<'_> {
    fn err(&self, key: impl Into<String>, reason: impl Into<String>) -> OfflineError {
        OfflineError::Input { file: self.file.to_owned(), key: key.into(), reason: reason.into() }
    }
    fn get<'v>(&self, v: &'v Value, key: &str, path: &str) -> Result<&'v Value, OfflineError> {
        v.get(key).ok_or_else(|| self.err(format!("{path}.{key}"), "missing"))
    }
    fn str<'v>(&self, v: &'v Value, key: &str, path: &str) -> Result<&'v str, OfflineError> {
        self.get(v, key, path)?
            .as_str()
            .ok_or_else(|| self.err(format!("{path}.{key}"), "not a string"))
    }
    fn f64s(&self, v: &Value, path: &str) -> Result<Vec<f64>, OfflineError> {
        v.as_array()
            .ok_or_else(|| self.err(path, "not an array"))?
            .iter()
            .enumerate()
            .map(|(i, x)| {
                x.as_f64().ok_or_else(|| self.err(format!("{path}[{i}]"), "not a number"))
            })
            .collect()
    }
    fn usize(&self, v: &Value, key: &str, path: &str) -> Result<usize, OfflineError> {
        self.get(v, key, path)?
            .as_u64()
            .map(|x| x as usize)
            .ok_or_else(|| self.err(format!("{path}.{key}"), "not a non-negative integer"))
    }
}

/// How one entry of the file's joint list maps onto hik's model.
enum JointMap {
    /// Free flyer: q[idx..idx+7] = position, quaternion xyzw.
    FreeFlyer { idx_q: usize },
    /// One scalar: q\[idx\].
    Scalar { idx_q: usize, col: usize },
    /// Unit-circle (continuous joint): angle = atan2(q[idx+1], q\[idx\]).
    Circle { idx_q: usize, col: usize },
}

/// `{LINK: 4×4 row-major world-from-link}` for every link after the last update.
fn placements_json(kin: &Kinematics) -> Map<String, Value> {
    let mut placements = Map::new();
    for (l, name) in kin.link_names().iter().enumerate() {
        let t = kin.link_pose(crate::model::LinkId(l as u16)).to_homogeneous();
        let rows: Vec<Value> =
            (0..4).map(|r| json!([t[(r, 0)], t[(r, 1)], t[(r, 2)], t[(r, 3)]])).collect();
        placements.insert(name.clone(), Value::Array(rows));
    }
    placements
}

/// One `point_jacobians` entry: the point's world position and its 6 × nv Jacobian (rows).
fn point_json(
    kin: &Kinematics,
    link: crate::model::LinkId,
    pl: &Vector3<f64>,
    jac: &mut Matrix6xX<f64>,
) -> Value {
    kin.point_jacobian(link, pl, jac);
    let pw = kin.point_world(link, pl);
    let rows: Vec<Value> =
        (0..6).map(|r| Value::Array((0..kin.nv()).map(|k| json!(jac[(r, k)])).collect())).collect();
    json!({
        "link": kin.link_name(link),
        "point_local": [pl.x, pl.y, pl.z],
        "point_world": [pw.x, pw.y, pw.z],
        "jacobian": rows,
    })
}

/// Run the command on the text of a file.
///
/// # Errors
/// Unreadable or ill-formed input, an unknown URDF, names the URDF lacks.
pub fn run(path: &Path, robots_dir: &Path) -> Result<Value, OfflineError> {
    let (text, file) = super::read_input(path)?;
    run_str(&text, &file, robots_dir)
}

/// As [`run`], on JSON text; `file` names it in messages.
///
/// # Errors
/// See [`run`].
pub fn run_str(text: &str, file: &str, robots_dir: &Path) -> Result<Value, OfflineError> {
    let c = Ctx { file };
    let doc: Value =
        serde_json::from_str(text).map_err(|e| c.err("$", format!("not JSON: {e}")))?;
    let schema = c.str(&doc, "schema", "$")?;
    if schema != INPUT_SCHEMA {
        return Err(c.err("$.schema", format!("\"{schema}\", expected \"{INPUT_SCHEMA}\"")));
    }
    let robot = c.get(&doc, "robot", "$")?;
    let urdf = c.str(robot, "urdf", "$.robot")?;
    let desc = crate::setup::read_urdf(&robots_dir.join(urdf))?;
    let floating = match c.str(robot, "root_joint", "$.robot")? {
        "fixed" => false,
        "free_flyer" => true,
        other => {
            return Err(c.err(
                "$.robot.root_joint",
                format!("\"{other}\", expected \"fixed\" or \"free_flyer\""),
            ));
        }
    };
    let v_names: Vec<&str> = c
        .get(robot, "v_names", "$.robot")?
        .as_array()
        .ok_or_else(|| c.err("$.robot.v_names", "not an array"))?
        .iter()
        .map(|v| v.as_str().unwrap_or(""))
        .collect();
    let joints_meta = c
        .get(robot, "joints", "$.robot")?
        .as_array()
        .ok_or_else(|| c.err("$.robot.joints", "not an array"))?;

    // Velocity columns: the file's v order. Our column = index of the joint among the scalar
    // entries of v_names (after the 6 base columns).
    let mut spec_joints = Vec::new();
    let mut maps = Vec::new();
    let base_cols = if floating { 6 } else { 0 };
    for (i, jm) in joints_meta.iter().enumerate() {
        let path = format!("$.robot.joints[{i}]");
        let name = c.str(jm, "name", &path)?;
        let ptype = c.str(jm, "pinocchio_type", &path)?;
        let idx_q = c.usize(jm, "idx_q", &path)?;
        let nq = c.usize(jm, "nq", &path)?;
        let idx_v = c.usize(jm, "idx_v", &path)?;
        let nv = c.usize(jm, "nv", &path)?;
        if ptype.contains("FreeFlyer") {
            if !floating || nq != 7 || nv != 6 || idx_v != 0 {
                return Err(c.err(path, "a free flyer must be the root joint, with nq 7 and nv 6"));
            }
            maps.push(JointMap::FreeFlyer { idx_q });
            continue;
        }
        if nv != 1 {
            return Err(c.err(path, format!("joint type {ptype} with nv = {nv} is not supported")));
        }
        let j = desc.joint_index(name).ok_or_else(|| {
            c.err(format!("{path}.name"), format!("no joint \"{name}\" in {urdf}"))
        })?;
        if v_names.get(idx_v) != Some(&name) {
            return Err(
                c.err(format!("{path}.idx_v"), format!("v_names[{idx_v}] is not \"{name}\""))
            );
        }
        if idx_v < base_cols {
            return Err(c.err(format!("{path}.idx_v"), "inside the base columns"));
        }
        spec_joints.push((idx_v - base_cols, j));
        let col = idx_v - base_cols;
        maps.push(match nq {
            1 => JointMap::Scalar { idx_q, col },
            2 => JointMap::Circle { idx_q, col },
            _ => return Err(c.err(path, format!("nq = {nq} is not supported"))),
        });
    }
    spec_joints.sort_unstable();
    if spec_joints.iter().enumerate().any(|(k, &(col, _))| k != col) {
        return Err(
            c.err("$.robot.joints", "the joints do not cover the velocity columns one to one")
        );
    }
    let joints: Vec<usize> = spec_joints.iter().map(|&(_, j)| j).collect();
    let limits = joints
        .iter()
        .map(|&j| {
            let l = desc.joints[j].limits;
            JointLimits::with_conservative_rates(l.lower, l.upper, l.velocity)
        })
        .collect();
    // Movable joints the file does not list are held at 0.
    let all = ModelSpec::all_movable(&desc, MimicMode::Independent, floating);
    let locked = all.joints.iter().filter(|j| !joints.contains(j)).map(|&j| (j, 0.0)).collect();
    let spec = ModelSpec { floating_base: floating, joints, limits, followers: Vec::new(), locked };
    let mut kin = Kinematics::new(&desc, &spec);

    let default_points = doc.get("points").cloned().unwrap_or(Value::Array(Vec::new()));
    let samples = c
        .get(&doc, "samples", "$")?
        .as_array()
        .ok_or_else(|| c.err("$.samples", "not an array"))?;
    let mut q = vec![0.0; kin.nq()];
    let mut jac = Matrix6xX::zeros(kin.nv());
    let mut out_samples = Vec::with_capacity(samples.len());
    for (si, s) in samples.iter().enumerate() {
        let path = format!("$.samples[{si}]");
        let qf = c.f64s(c.get(s, "q", &path)?, &format!("{path}.q"))?;
        let at = |i: usize| {
            qf.get(i)
                .copied()
                .ok_or_else(|| c.err(format!("{path}.q"), format!("too short: no entry {i}")))
        };
        let mut root = IsometryMatrix3::identity();
        for m in &maps {
            match *m {
                JointMap::FreeFlyer { idx_q } => {
                    let t = Translation3::new(at(idx_q)?, at(idx_q + 1)?, at(idx_q + 2)?);
                    let quat = Quaternion::new(
                        at(idx_q + 6)?,
                        at(idx_q + 3)?,
                        at(idx_q + 4)?,
                        at(idx_q + 5)?,
                    );
                    let r = UnitQuaternion::from_quaternion(quat).to_rotation_matrix();
                    root = IsometryMatrix3::from_parts(t, r);
                }
                JointMap::Scalar { idx_q, col } => q[col] = at(idx_q)?,
                JointMap::Circle { idx_q, col } => q[col] = at(idx_q + 1)?.atan2(at(idx_q)?),
            }
        }
        kin.set_root_pose(&root);
        if kin.update(&q) != crate::model::KinStatus::Ok {
            return Err(c.err(format!("{path}.q"), "non-finite position"));
        }
        let placements = placements_json(&kin);
        let points = s.get("point_jacobians").unwrap_or(&default_points);
        let points = points
            .as_array()
            .ok_or_else(|| c.err(format!("{path}.point_jacobians"), "not an array"))?;
        let mut pj = Vec::with_capacity(points.len());
        for (pi, p) in points.iter().enumerate() {
            let ppath = format!("{path}.point_jacobians[{pi}]");
            let link_name = c.str(p, "link", &ppath)?;
            let link = kin.link_id(link_name).ok_or_else(|| {
                c.err(format!("{ppath}.link"), format!("no link \"{link_name}\" in {urdf}"))
            })?;
            let pl = c.f64s(c.get(p, "point_local", &ppath)?, &format!("{ppath}.point_local"))?;
            if pl.len() != 3 {
                return Err(c.err(format!("{ppath}.point_local"), "expected 3 numbers"));
            }
            let pl = Vector3::new(pl[0], pl[1], pl[2]);
            pj.push(point_json(&kin, link, &pl, &mut jac));
        }
        out_samples.push(json!({"link_placements": placements, "point_jacobians": pj}));
    }
    Ok(json!({"schema": OUTPUT_SCHEMA, "samples": out_samples}))
}

/// World-from-link poses of a loaded robot at q = 0 clamped into the limits, and the
/// Jacobian at the origin of each capsule's link, as `hik.kinematics.result.v1` with one
/// sample (what `hikd kinematics builtin:NAME` prints).
pub fn zero_pose_report(loaded: &crate::setup::LoadedRobot) -> Value {
    let mut kin = loaded.kinematics.clone();
    let q: Vec<f64> =
        kin.limits().iter().map(|l| 0.0_f64.clamp(l.lower.min(0.0), l.upper.max(0.0))).collect();
    let _ = kin.update(&q);
    let placements = placements_json(&kin);
    let mut jac = Matrix6xX::zeros(kin.nv());
    let mut pj = Vec::new();
    for cap in &loaded.config.robot.capsules {
        let link = crate::model::LinkId(cap.link as u16);
        let p = Vector3::from(cap.a);
        pj.push(point_json(&kin, link, &p, &mut jac));
    }
    json!({"schema": OUTPUT_SCHEMA, "q_names": kin.joint_names(), "q": q, "samples": [{"link_placements": placements, "point_jacobians": pj}]})
}
