//! Tasks: what a level of the hierarchy asks of the joint velocities q̇, as rows
//! `lo ≤ a·q̇ ≤ hi` written into a solver level.
//!
//! A task has a kind (what it measures), a gain \[1/s\], a target, optional per-row weights
//! and an optional feed-forward velocity. Equality tasks ask `J q̇ = gain · e + v_ff` (e the
//! error to the target, J the task Jacobian); inequality tasks bound the same quantity from one
//! or both sides: a coordinate must stay within `[lo, hi]`, so its rate is bounded by
//! `gain · (lo − x) + v_ff ≤ J q̇ ≤ gain · (hi − x) + v_ff`.
//!
//! Frames: targets, errors and Jacobians are in the world frame; a point task's point is given
//! in its link's frame. Rates in SI units (m/s, rad/s). Writing rows allocates nothing.
//!
//! Kinds: point position, link orientation, link pose, the pose of a frame relative to another,
//! gaze (an axis pointing at a point), centre of mass (position, and inside a support polygon),
//! joint posture, joint position and velocity limits. Self- and external-collision avoidance
//! are the rows of [`crate::collision`].

use nalgebra::{IsometryMatrix3, Matrix3, Rotation3, Vector3};

use crate::model::{Kinematics, LinkId};

/// Rows [`Task::write`] can report errors for on its own stack (a limit task has one row per
/// joint: at most the largest velocity dimension).
const MAX_ERROR_ROWS: usize = crate::model::MAX_VELOCITY_COLUMNS;

/// What a task measures.
#[derive(Debug, Clone, PartialEq)]
pub enum TaskKind {
    /// Position of a point fixed in a link (link frame \[m\]); `mask` selects world axes.
    Position {
        /// The link.
        link: LinkId,
        /// The point in the link frame \[m\].
        point: Vector3<f64>,
        /// Which of x, y, z are controlled.
        mask: [bool; 3],
    },
    /// Orientation of a link (3 rows, world axes).
    Orientation {
        /// The link.
        link: LinkId,
    },
    /// Position of a point and orientation of its link (6 rows: linear then angular).
    Pose {
        /// The link.
        link: LinkId,
        /// The point in the link frame \[m\].
        point: Vector3<f64>,
    },
    /// Pose of a point of `link` relative to `base` (6 rows: linear then angular, world axes);
    /// the target is the point frame's pose in `base`'s frame ([`Target::Pose`]).
    RelativePose {
        /// The moving link.
        link: LinkId,
        /// The point in `link`'s frame \[m\].
        point: Vector3<f64>,
        /// The reference link.
        base: LinkId,
    },
    /// `axis` of `link` (link frame, unit), from `point` (link frame), points at a world point
    /// ([`Target::Position`]): 2 rows, the target's coordinates in the plane normal to the
    /// axis divided by its depth along it, driven to 0. A target behind the plane through
    /// `point` is treated as at 84° off the axis (the depth is clamped to 0.1 × distance), so the
    /// axis still turns towards it.
    Gaze {
        /// The link.
        link: LinkId,
        /// Origin of the axis in the link frame \[m\].
        point: Vector3<f64>,
        /// The axis, link frame (unit).
        axis: Vector3<f64>,
    },
    /// Centre of mass of the modelled links (URDF masses) towards [`Target::Position`]; `mask`
    /// selects world axes.
    CenterOfMass {
        /// Which of x, y, z are controlled.
        mask: [bool; 3],
    },
    /// Centre of mass (x, y) inside a convex polygon (world x, y \[m\], either orientation):
    /// one inequality row per edge, `n_eᵀ ċ ≤ gain · (b_e − n_eᵀ c)` with the outward normal
    /// n_e; bounds and target are not used.
    SupportPolygon {
        /// The vertices.
        vertices: Vec<[f64; 2]>,
    },
    /// Joint positions towards targets, on the listed velocity columns.
    Posture {
        /// Velocity columns (= indices into q for a fixed base).
        columns: Vec<usize>,
    },
    /// Joint position limits as inequality rows on every joint column: the rate that reaches
    /// the limit in `1/gain` seconds, bounded by the velocity limit, never excluding 0.
    JointPositionLimits,
    /// `−v_max ≤ q̇ ≤ v_max` on every joint column.
    JointVelocityLimits,
}

/// The target of a task (in world frame; joint values in q order for the posture).
#[derive(Debug, Clone, PartialEq)]
pub enum Target {
    /// A point position \[m\].
    Position(Vector3<f64>),
    /// A world-from-link orientation.
    Orientation(Rotation3<f64>),
    /// A world-from-link pose (its translation is the point's target).
    Pose(IsometryMatrix3<f64>),
    /// Joint values, one per posture column \[rad | m\].
    Joints(Vec<f64>),
    /// No target (limit tasks).
    None,
}

/// Equality, or bounds on the task coordinates (relative to the target: `lo ≤ x − x* ≤ hi`
/// per row, ±∞ allowed).
#[derive(Debug, Clone, PartialEq)]
pub enum Bounds {
    /// `J q̇ = gain e + v_ff`.
    Equality,
    /// Per-row bounds on the coordinate offset from the target.
    Range {
        /// Lower offsets (one per row) \[m | rad\].
        lo: Vec<f64>,
        /// Upper offsets (one per row).
        hi: Vec<f64>,
    },
}

/// A task ready for the cycle.
#[derive(Debug, Clone, PartialEq)]
pub struct Task {
    /// What it measures.
    pub kind: TaskKind,
    /// Target.
    pub target: Target,
    /// Gain \[1/s\] (> 0).
    pub gain: f64,
    /// Equality or bounds.
    pub bounds: Bounds,
    /// Row weights (one per row; empty: all 1).
    pub weights: Vec<f64>,
    /// Feed-forward task velocity (one per row; empty: none) \[m/s | rad/s\].
    pub feed_forward: Vec<f64>,
}

/// Why a row set could not be written.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TaskStatus {
    /// Rows written.
    Ok,
    /// The target does not fit the kind (wrong variant or length).
    BadTarget,
    /// A non-finite number in the rows or bounds (nothing usable was written: zero rows with
    /// free bounds instead).
    NonFinite,
}

impl Task {
    /// Rows of this task.
    pub fn rows(&self, kin: &Kinematics) -> usize {
        match &self.kind {
            TaskKind::Position { mask, .. } => mask.iter().filter(|m| **m).count(),
            TaskKind::Orientation { .. } => 3,
            TaskKind::Pose { .. } | TaskKind::RelativePose { .. } => 6,
            TaskKind::Gaze { .. } => 2,
            TaskKind::CenterOfMass { mask } => mask.iter().filter(|m| **m).count(),
            TaskKind::SupportPolygon { vertices } => vertices.len(),
            TaskKind::Posture { columns } => columns.len(),
            TaskKind::JointPositionLimits | TaskKind::JointVelocityLimits => kin.limits().len(),
        }
    }

    /// Write the task's rows into `a` (row-major, `rows × nv`), `lo`, `hi`, at the kinematics'
    /// current configuration `q`, for a control period `period` \[s\] (limit rows use it).
    /// `jac` is scratch of `6 × nv` (column-major). Allocates nothing.
    ///
    /// # Panics
    /// If a buffer is shorter than the task needs.
    pub fn write(
        &self,
        kin: &Kinematics,
        q: &[f64],
        period: f64,
        jac: &mut [f64],
        a: &mut [f64],
        lo: &mut [f64],
        hi: &mut [f64],
    ) -> TaskStatus {
        let mut err = [0.0; MAX_ERROR_ROWS];
        self.write_with_error(kin, q, period, jac, a, lo, hi, &mut err)
    }

    /// [`Task::write`], and the task error per row into `err`: target − current for an
    /// equality (unweighted, \[m | rad\]), the distance outside the bounds for an inequality
    /// (0 inside). Limit tasks write 0. Allocates nothing.
    ///
    /// # Panics
    /// If a buffer is shorter than the task needs.
    pub fn write_with_error(
        &self,
        kin: &Kinematics,
        q: &[f64],
        period: f64,
        jac: &mut [f64],
        a: &mut [f64],
        lo: &mut [f64],
        hi: &mut [f64],
        err: &mut [f64],
    ) -> TaskStatus {
        let nv = kin.nv();
        let m = self.rows(kin);
        a[..m * nv].fill(0.0);
        err[..m].fill(0.0);
        // Desired rates (equality) or rate bounds, before weights.
        let status = self.fill(kin, q, period, jac, a, lo, hi, err);
        if status != TaskStatus::Ok {
            free_rows(&mut a[..m * nv], &mut lo[..m], &mut hi[..m]);
            return status;
        }
        for i in 0..m {
            let w = self.weights.get(i).copied().unwrap_or(1.0);
            if w != 1.0 {
                for v in &mut a[i * nv..(i + 1) * nv] {
                    *v *= w;
                }
                lo[i] *= w;
                hi[i] *= w;
                if w < 0.0 {
                    std::mem::swap(&mut lo[i], &mut hi[i]);
                }
            }
        }
        let finite = a[..m * nv].iter().all(|v| v.is_finite())
            && lo[..m].iter().zip(&hi[..m]).all(|(l, h)| !l.is_nan() && !h.is_nan() && l <= h);
        if !finite {
            free_rows(&mut a[..m * nv], &mut lo[..m], &mut hi[..m]);
            return TaskStatus::NonFinite;
        }
        TaskStatus::Ok
    }

    #[allow(clippy::too_many_arguments)]
    fn fill(
        &self,
        kin: &Kinematics,
        q: &[f64],
        period: f64,
        jac: &mut [f64],
        a: &mut [f64],
        lo: &mut [f64],
        hi: &mut [f64],
        errs: &mut [f64],
    ) -> TaskStatus {
        let nv = kin.nv();
        let base = nv - kin.limits().len();
        let qbase = q.len() - kin.limits().len();
        let ff = |i: usize| self.feed_forward.get(i).copied().unwrap_or(0.0);
        // Row i asks for rate `err_i` (the error to the target, per second at gain 1).
        let mut set_rate = |i: usize, err: f64, lo: &mut [f64], hi: &mut [f64]| match &self.bounds {
            Bounds::Equality => {
                let v = self.gain * err + ff(i);
                lo[i] = v;
                hi[i] = v;
                errs[i] = err;
            }
            Bounds::Range { lo: l, hi: h } => {
                // x − x* = −err; keep it in [l, h]: rate in [g (l + err), g (h + err)].
                let (lb, ub) = (
                    l.get(i).copied().unwrap_or(f64::NEG_INFINITY),
                    h.get(i).copied().unwrap_or(f64::INFINITY),
                );
                lo[i] = self.gain * (lb + err) + ff(i);
                hi[i] = self.gain * (ub + err) + ff(i);
                errs[i] = (lb + err).max(0.0) + (-err - ub).max(0.0);
            }
        };
        match (&self.kind, &self.target) {
            (TaskKind::Position { link, point, mask }, Target::Position(t)) => {
                let p = kin.point_world(*link, point);
                kin.point_jacobian_world_slice(*link, &p, jac);
                let e = t - p;
                let mut i = 0;
                for axis in 0..3 {
                    if mask[axis] {
                        for c in 0..nv {
                            a[i * nv + c] = jac[6 * c + axis];
                        }
                        set_rate(i, e[axis], lo, hi);
                        i += 1;
                    }
                }
            }
            (TaskKind::Orientation { link }, Target::Orientation(t)) => {
                let e = orientation_error(t.matrix(), kin.link_pose(*link).rotation.matrix());
                let p = kin.link_pose(*link).translation.vector;
                kin.point_jacobian_world_slice(*link, &p, jac);
                for i in 0..3 {
                    for c in 0..nv {
                        a[i * nv + c] = jac[6 * c + 3 + i];
                    }
                    set_rate(i, e[i], lo, hi);
                }
            }
            (TaskKind::Pose { link, point }, Target::Pose(t)) => {
                let p = kin.point_world(*link, point);
                kin.point_jacobian_world_slice(*link, &p, jac);
                let el = t.translation.vector - p;
                let ea =
                    orientation_error(t.rotation.matrix(), kin.link_pose(*link).rotation.matrix());
                for i in 0..6 {
                    for c in 0..nv {
                        a[i * nv + c] = jac[6 * c + i];
                    }
                    set_rate(i, if i < 3 { el[i] } else { ea[i - 3] }, lo, hi);
                }
            }
            (TaskKind::RelativePose { link, point, base }, Target::Pose(rel)) => {
                let pa = kin.point_world(*link, point);
                let tw = kin.link_pose(*base) * rel;
                kin.point_jacobian_world_slice(*link, &pa, jac);
                for i in 0..6 {
                    for c in 0..nv {
                        a[i * nv + c] = jac[6 * c + i];
                    }
                }
                // The target moves with the base: subtract the base's motion at the target.
                kin.point_jacobian_world_slice(*base, &tw.translation.vector, jac);
                let el = tw.translation.vector - pa;
                let ea =
                    orientation_error(tw.rotation.matrix(), kin.link_pose(*link).rotation.matrix());
                for i in 0..6 {
                    for c in 0..nv {
                        a[i * nv + c] -= jac[6 * c + i];
                    }
                    set_rate(i, if i < 3 { el[i] } else { ea[i - 3] }, lo, hi);
                }
            }
            (TaskKind::Gaze { link, point, axis }, Target::Position(t)) => {
                let o = kin.point_world(*link, point);
                kin.point_jacobian_world_slice(*link, &o, jac);
                let rot = kin.link_pose(*link).rotation.matrix();
                let (u1, u2) = perpendicular_pair(axis);
                let (ax, u) = (rot * axis, [rot * u1, rot * u2]);
                let r = t - o;
                let dist = r.norm();
                if !(dist > 1e-9) {
                    // Target at the origin: nothing to point at.
                    set_rate(0, 0.0, lo, hi);
                    set_rate(1, 0.0, lo, hi);
                    return TaskStatus::Ok;
                }
                let z = ax.dot(&r).max(0.1 * dist);
                let az = ax.cross(&r);
                for (i, ui) in u.iter().enumerate() {
                    let x = ui.dot(&r);
                    let ur = ui.cross(&r);
                    for c in 0..nv {
                        let jv = Vector3::new(jac[6 * c], jac[6 * c + 1], jac[6 * c + 2]);
                        let jw = Vector3::new(jac[6 * c + 3], jac[6 * c + 4], jac[6 * c + 5]);
                        // d(x/z) = (ẋ z − x ż)/z² with ẋ = (u × r)·ω − u·v, ż = (a × r)·ω − a·v.
                        let dx = ur.dot(&jw) - ui.dot(&jv);
                        let dz = az.dot(&jw) - ax.dot(&jv);
                        a[i * nv + c] = dx / z - x / (z * z) * dz;
                    }
                    set_rate(i, -x / z, lo, hi);
                }
            }
            (TaskKind::CenterOfMass { mask }, Target::Position(t)) => {
                if !(kin.total_mass() > 0.0) {
                    return TaskStatus::BadTarget;
                }
                let e = t - kin.com();
                let mut i = 0;
                for axis in 0..3 {
                    if mask[axis] {
                        kin.add_com_row(
                            &Vector3::ith(axis, 1.0),
                            1.0,
                            &mut a[i * nv..(i + 1) * nv],
                        );
                        set_rate(i, e[axis], lo, hi);
                        i += 1;
                    }
                }
            }
            (TaskKind::SupportPolygon { vertices }, _) => {
                if !(kin.total_mass() > 0.0) || vertices.len() < 3 {
                    return TaskStatus::BadTarget;
                }
                let c = kin.com();
                let orient = polygon_orientation(vertices);
                let m = vertices.len();
                for k in 0..m {
                    let (p0, p1) = (vertices[k], vertices[(k + 1) % m]);
                    let d = Vector3::new(p1[0] - p0[0], p1[1] - p0[1], 0.0);
                    // Outward normal: right of the edge for a counter-clockwise polygon.
                    let n = Vector3::new(d.y, -d.x, 0.0) * (orient / d.norm());
                    let b = n.x * p0[0] + n.y * p0[1];
                    let x = n.x * c.x + n.y * c.y;
                    kin.add_com_row(&n, 1.0, &mut a[k * nv..(k + 1) * nv]);
                    lo[k] = f64::NEG_INFINITY;
                    hi[k] = self.gain * (b - x) + ff(k);
                    errs[k] = (x - b).max(0.0);
                }
            }
            (TaskKind::Posture { columns }, Target::Joints(t)) => {
                if t.len() != columns.len() {
                    return TaskStatus::BadTarget;
                }
                for (i, &c) in columns.iter().enumerate() {
                    if c < base || c >= nv {
                        return TaskStatus::BadTarget;
                    }
                    a[i * nv + c] = 1.0;
                    set_rate(i, t[i] - q[qbase + c - base], lo, hi);
                }
            }
            (TaskKind::JointPositionLimits, _) => {
                for (i, l) in kin.limits().iter().enumerate() {
                    a[i * nv + base + i] = 1.0;
                    let x = q[qbase + i];
                    // Reach the limit in 1/gain seconds at most, and not past it in one period;
                    // 0 always allowed (feasible at rest even outside the range).
                    let g = self.gain.min(1.0 / period);
                    let up = (g * (l.upper - x)).min(l.velocity).max(0.0);
                    let dn = (g * (l.lower - x)).max(-l.velocity).min(0.0);
                    lo[i] = dn;
                    hi[i] = up;
                }
            }
            (TaskKind::JointVelocityLimits, _) => {
                for (i, l) in kin.limits().iter().enumerate() {
                    a[i * nv + base + i] = 1.0;
                    lo[i] = -l.velocity;
                    hi[i] = l.velocity;
                }
            }
            _ => return TaskStatus::BadTarget,
        }
        TaskStatus::Ok
    }
}

/// Two unit vectors completing the unit `axis` to a right-handed orthonormal frame.
fn perpendicular_pair(axis: &Vector3<f64>) -> (Vector3<f64>, Vector3<f64>) {
    let helper = if axis.x.abs() < 0.9 { Vector3::x() } else { Vector3::y() };
    let u1 = axis.cross(&helper).normalize();
    (u1, axis.cross(&u1))
}

/// +1 for a counter-clockwise polygon, −1 for a clockwise one (by its signed area).
pub fn polygon_orientation(v: &[[f64; 2]]) -> f64 {
    let m = v.len();
    let area: f64 = (0..m).map(|k| v[k][0] * v[(k + 1) % m][1] - v[(k + 1) % m][0] * v[k][1]).sum();
    if area >= 0.0 { 1.0 } else { -1.0 }
}

/// Whether the polygon is strictly convex with non-degenerate edges (either orientation).
pub fn polygon_is_convex(v: &[[f64; 2]]) -> bool {
    let m = v.len();
    if m < 3 {
        return false;
    }
    let scale = v.iter().flat_map(|p| p.iter()).fold(0.0f64, |a, x| a.max(x.abs())).max(1e-3);
    let mut sign = 0.0;
    for k in 0..m {
        let (p0, p1, p2) = (v[k], v[(k + 1) % m], v[(k + 2) % m]);
        let e = [p1[0] - p0[0], p1[1] - p0[1]];
        let f = [p2[0] - p1[0], p2[1] - p1[1]];
        if (e[0] * e[0] + e[1] * e[1]).sqrt() < 1e-6 * scale {
            return false;
        }
        let cross = e[0] * f[1] - e[1] * f[0];
        if cross.abs() <= 1e-12 * scale * scale {
            return false;
        }
        if sign == 0.0 {
            sign = cross.signum();
        } else if cross.signum() != sign {
            return false;
        }
    }
    true
}

/// Rows that ask nothing: zero coefficients, infinite bounds (the solver never activates them).
fn free_rows(a: &mut [f64], lo: &mut [f64], hi: &mut [f64]) {
    a.fill(0.0);
    lo.fill(f64::NEG_INFINITY);
    hi.fill(f64::INFINITY);
}

/// Rotation vector (world axes) that turns `current` into `target`: `log(target · currentᵀ)`.
///
/// From the skew part and the trace (θ = atan2(sin θ, cos θ)), accurate down to tiny angles,
/// where an arccos of the trace loses half the digits; near π it falls back to nalgebra's
/// eigen-axis form.
pub fn orientation_error(target: &Matrix3<f64>, current: &Matrix3<f64>) -> Vector3<f64> {
    let r = target * current.transpose();
    let v = 0.5 * Vector3::new(r[(2, 1)] - r[(1, 2)], r[(0, 2)] - r[(2, 0)], r[(1, 0)] - r[(0, 1)]);
    let s = v.norm();
    let c = 0.5 * (r.trace() - 1.0);
    if c < -0.99 {
        return Rotation3::from_matrix_unchecked(r).scaled_axis();
    }
    let theta = s.atan2(c);
    if s > 1e-300 { v * (theta / s) } else { v }
}

#[cfg(test)]
mod tests;
