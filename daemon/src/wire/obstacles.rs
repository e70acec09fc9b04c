//! Obstacles as clients publish them ([`ObstacleMsg`], world frame), checked before use: a
//! message adds or refreshes the obstacle with its id and sets its expiry to reception time +
//! ttl; ttl ≤ 0 removes it.

use hik_shm_types::{ObstacleMsg, ShapeCode};
use nalgebra::{IsometryMatrix3, Quaternion, Translation3, UnitQuaternion, Vector3};

use crate::collision::{Obstacle, ObstacleTable, Shape, TableRefusal};

/// Why an obstacle message was refused.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ObstacleRefusal {
    /// Unknown shape code.
    BadShape,
    /// A non-finite number, a negative or zero size, or a zero quaternion.
    Invalid,
    /// Every slot is taken by a live obstacle.
    Full,
}

/// Largest accepted obstacle size (radius, half length, half extent) \[m\].
pub const MAX_OBSTACLE_SIZE: f64 = 100.0;

/// The obstacle a message describes (world frame), checked.
///
/// # Errors
/// [`ObstacleRefusal::BadShape`] or [`ObstacleRefusal::Invalid`].
pub fn obstacle_from_msg(m: &ObstacleMsg) -> Result<Obstacle, ObstacleRefusal> {
    let size_ok = |v: f64| (0.0..=MAX_OBSTACLE_SIZE).contains(&v);
    let shape = match ShapeCode::from_u32(m.shape).ok_or(ObstacleRefusal::BadShape)? {
        ShapeCode::Sphere => Shape::Sphere { radius: m.size[0] },
        ShapeCode::Capsule => Shape::Capsule { radius: m.size[0], half_length: m.size[1] },
        ShapeCode::Box => Shape::Box { half_extents: Vector3::from(m.size) },
    };
    let sizes: &[f64] = match shape {
        Shape::Sphere { .. } => &m.size[..1],
        Shape::Capsule { .. } => &m.size[..2],
        Shape::Box { .. } => &m.size[..],
    };
    if !sizes.iter().all(|&v| size_ok(v)) || !(m.size[0] > 0.0) {
        return Err(ObstacleRefusal::Invalid);
    }
    let [x, y, z, w] = m.orientation;
    let quat = Quaternion::new(w, x, y, z);
    let n = quat.norm();
    if !(n.is_finite() && n > 1e-9) {
        return Err(ObstacleRefusal::Invalid);
    }
    let rot = UnitQuaternion::from_quaternion(quat).to_rotation_matrix();
    let o = Obstacle {
        shape,
        pose: IsometryMatrix3::from_parts(Translation3::from(Vector3::from(m.position)), rot),
        linear_velocity: Vector3::from(m.linear_velocity),
        angular_velocity: Vector3::from(m.angular_velocity),
    };
    if !o.is_valid() || !m.ttl_s.is_finite() {
        return Err(ObstacleRefusal::Invalid);
    }
    Ok(o)
}

/// Add, refresh or (ttl ≤ 0) remove the obstacle of `m` in `table`, received at `now_s`
/// \[s\]. Allocates nothing.
///
/// # Errors
/// [`ObstacleRefusal`]; the table is unchanged.
pub fn apply_obstacle(
    table: &mut ObstacleTable,
    m: &ObstacleMsg,
    now_s: f64,
) -> Result<(), ObstacleRefusal> {
    if m.ttl_s <= 0.0 {
        table.remove(m.id);
        return Ok(());
    }
    let o = obstacle_from_msg(m)?;
    table.set(m.id, o, now_s + m.ttl_s).map_err(|e| match e {
        TableRefusal::Full => ObstacleRefusal::Full,
        TableRefusal::Invalid => ObstacleRefusal::Invalid,
    })
}
