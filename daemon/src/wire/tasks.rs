//! Tasks as clients send them ([`hik_shm_types::TaskSpec`]), checked and turned into
//! [`Task`]s. Every refusal is a precise [`ResultCode`]; nothing here panics on any input.
//! Runs off the real-time thread (it allocates the task's vectors).

use hik_shm_types::{
    MAX_CLIENT_LEVELS, MAX_TASK_ROWS, ResultCode, TASK_FEED_FORWARD, TASK_INEQUALITY, TASK_WEIGHTS,
    TaskKindCode, TaskSpec, decode_name,
};
use nalgebra::{IsometryMatrix3, Quaternion, Translation3, UnitQuaternion, Vector3};

use crate::model::Kinematics;
use crate::tasks::{Bounds, Target, Task, TaskKind};

/// Largest accepted gain \[1/s\].
pub const MAX_GAIN: f64 = 1e4;
/// Largest accepted |coordinate| of a target or point \[m\].
pub const MAX_COORD: f64 = 1e3;

/// A task from its spec: `(level, active, task)`.
///
/// # Errors
/// The [`ResultCode`] of the first problem found, in this order: kind, level, gain,
/// non-finite numbers, frame, rows (axes, joints), bounds and weights.
pub fn task_from_spec(spec: &TaskSpec, kin: &Kinematics) -> Result<(u8, bool, Task), ResultCode> {
    let kind = TaskKindCode::from_u32(spec.kind).ok_or(ResultCode::BadKind)?;
    let level = usize::try_from(spec.level).unwrap_or(usize::MAX);
    if level >= MAX_CLIENT_LEVELS {
        return Err(ResultCode::BadLevel);
    }
    if spec.gain.is_nan() || spec.gain.is_infinite() {
        return Err(ResultCode::NonFinite);
    }
    if !(spec.gain > 0.0 && spec.gain <= MAX_GAIN) {
        return Err(ResultCode::BadGain);
    }
    let finite = |v: &[f64]| v.iter().all(|x| x.is_finite() && x.abs() <= MAX_COORD);
    let inequality = spec.options & TASK_INEQUALITY != 0;
    let rows_ok = |v: &[f64]| v.iter().all(|x| !x.is_nan());
    if !finite(&spec.point)
        || !finite(&spec.position)
        || !spec.orientation.iter().all(|x| x.is_finite())
        || !spec.values.iter().all(|x| x.is_finite())
        || !spec.weights.iter().all(|x| x.is_finite())
        || !spec.feed_forward.iter().all(|x| x.is_finite())
        || (inequality && !(rows_ok(&spec.lo) && rows_ok(&spec.hi)))
    {
        return Err(ResultCode::NonFinite);
    }
    let link =
        || decode_name(&spec.frame).and_then(|n| kin.link_id(n)).ok_or(ResultCode::UnknownFrame);
    let rotation = || {
        let [x, y, z, w] = spec.orientation;
        let q = Quaternion::new(w, x, y, z);
        if !(q.norm() > 1e-9) {
            return Err(ResultCode::NonFinite);
        }
        Ok(UnitQuaternion::from_quaternion(q).to_rotation_matrix())
    };
    let (kind, target) = match kind {
        TaskKindCode::Position => {
            let axes = if spec.axes == 0 { 0b111 } else { spec.axes };
            if axes & !0b111 != 0 {
                return Err(ResultCode::BadShape);
            }
            let mask = [axes & 1 != 0, axes & 2 != 0, axes & 4 != 0];
            (
                TaskKind::Position { link: link()?, point: Vector3::from(spec.point), mask },
                Target::Position(Vector3::from(spec.position)),
            )
        }
        TaskKindCode::Orientation => {
            let link = link()?;
            (TaskKind::Orientation { link }, Target::Orientation(rotation()?))
        }
        TaskKindCode::Pose => {
            let link = link()?;
            let pose = IsometryMatrix3::from_parts(
                Translation3::from(Vector3::from(spec.position)),
                rotation()?,
            );
            (TaskKind::Pose { link, point: Vector3::from(spec.point) }, Target::Pose(pose))
        }
        TaskKindCode::RelativePose => {
            let link = link()?;
            let base = decode_name(&spec.frame2)
                .and_then(|n| kin.link_id(n))
                .ok_or(ResultCode::UnknownFrame)?;
            let pose = IsometryMatrix3::from_parts(
                Translation3::from(Vector3::from(spec.position)),
                rotation()?,
            );
            (
                TaskKind::RelativePose { link, point: Vector3::from(spec.point), base },
                Target::Pose(pose),
            )
        }
        TaskKindCode::Gaze => {
            let link = link()?;
            let axis = Vector3::from(spec.axis);
            if !axis.iter().all(|x| x.is_finite()) {
                return Err(ResultCode::NonFinite);
            }
            let n = axis.norm();
            if !(n > 1e-9) {
                return Err(ResultCode::BadShape);
            }
            (
                TaskKind::Gaze { link, point: Vector3::from(spec.point), axis: axis / n },
                Target::Position(Vector3::from(spec.position)),
            )
        }
        TaskKindCode::CenterOfMass => {
            if !(kin.total_mass() > 0.0) {
                return Err(ResultCode::NoMass);
            }
            let axes = if spec.axes == 0 { 0b111 } else { spec.axes };
            if axes & !0b111 != 0 {
                return Err(ResultCode::BadShape);
            }
            (
                TaskKind::CenterOfMass { mask: [axes & 1 != 0, axes & 2 != 0, axes & 4 != 0] },
                Target::Position(Vector3::from(spec.position)),
            )
        }
        TaskKindCode::SupportPolygon => {
            if !(kin.total_mass() > 0.0) {
                return Err(ResultCode::NoMass);
            }
            let n = usize::try_from(spec.vertex_count).unwrap_or(usize::MAX);
            if !(3..=MAX_TASK_ROWS).contains(&n) {
                return Err(ResultCode::BadShape);
            }
            let v = &spec.vertices[..n];
            if !v.iter().flatten().all(|x| x.is_finite() && x.abs() <= MAX_COORD) {
                return Err(ResultCode::NonFinite);
            }
            if !crate::tasks::polygon_is_convex(v) {
                return Err(ResultCode::BadShape);
            }
            (TaskKind::SupportPolygon { vertices: v.to_vec() }, Target::None)
        }
        TaskKindCode::Posture => {
            let n = usize::try_from(spec.joint_count).unwrap_or(usize::MAX);
            let joints = kin.limits().len();
            if n == 0 || n > MAX_TASK_ROWS {
                return Err(ResultCode::BadShape);
            }
            let base = kin.nv() - joints;
            let mut columns = Vec::with_capacity(n);
            for &j in &spec.joints[..n] {
                let j = usize::try_from(j).unwrap_or(usize::MAX);
                if j >= joints || columns.contains(&(base + j)) {
                    return Err(ResultCode::BadShape);
                }
                columns.push(base + j);
            }
            (TaskKind::Posture { columns }, Target::Joints(spec.values[..n].to_vec()))
        }
    };
    let mut task = Task {
        kind,
        target,
        gain: spec.gain,
        bounds: Bounds::Equality,
        weights: Vec::new(),
        feed_forward: Vec::new(),
    };
    let m = task.rows(kin);
    if m == 0 || m > MAX_TASK_ROWS {
        return Err(ResultCode::BadShape);
    }
    if inequality {
        let (lo, hi) = (&spec.lo[..m], &spec.hi[..m]);
        if lo
            .iter()
            .zip(hi)
            .any(|(l, h)| !(l <= h) || *l == f64::INFINITY || *h == f64::NEG_INFINITY)
        {
            return Err(ResultCode::BadBounds);
        }
        task.bounds = Bounds::Range { lo: lo.to_vec(), hi: hi.to_vec() };
    }
    if spec.options & TASK_WEIGHTS != 0 {
        let w = &spec.weights[..m];
        if !w.iter().all(|&w| w > 0.0 && w <= 1e6) {
            return Err(ResultCode::BadBounds);
        }
        task.weights = w.to_vec();
    }
    if spec.options & TASK_FEED_FORWARD != 0 {
        task.feed_forward = spec.feed_forward[..m].to_vec();
    }
    Ok((spec.level as u8, spec.active != 0, task))
}
