//! Obstacles as clients publish them: by id, with a time to live, checked before use.
//!
//! A message ([`hik_shm_types::ObstacleMsg`], world frame) adds or refreshes the obstacle with
//! its id and sets its expiry to reception time + ttl; ttl ≤ 0 removes it. Expired obstacles
//! are dropped by [`ObstacleTable::expire`]. Each obstacle keeps its slot for its whole life
//! (so that the collision model's per-slot hysteresis and normal hints stay with it); a free
//! slot below the highest used one holds a parked, far-away point that the broad phase skips.

use hik_shm_types::{ObstacleMsg, ShapeCode};
use nalgebra::{IsometryMatrix3, Quaternion, Translation3, UnitQuaternion, Vector3};

use super::{CollisionModel, Obstacle, Shape};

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

/// A point far from any robot (1000 km): the broad phase skips it at once.
fn parked() -> Obstacle {
    Obstacle::fixed(
        Shape::Sphere { radius: 0.0 },
        IsometryMatrix3::from_parts(
            Translation3::new(1e6, 1e6, 1e6),
            nalgebra::Rotation3::identity(),
        ),
    )
}

/// Live obstacles by id with expiry times; everything preallocated.
#[derive(Debug, Clone)]
pub struct ObstacleTable {
    /// Per slot: (id, expiry \[s\]) of a live obstacle.
    live: Vec<Option<(u32, f64)>>,
    items: Vec<Obstacle>,
    /// Slots in use: `items[..used]` go to the collision model.
    used: usize,
    changed: bool,
    /// Slots whose obstacle changed identity since the last sync.
    renewed: Vec<bool>,
}

impl ObstacleTable {
    /// Room for `capacity` obstacles.
    pub fn new(capacity: usize) -> Self {
        Self {
            live: vec![None; capacity],
            items: vec![parked(); capacity],
            used: 0,
            changed: false,
            renewed: vec![false; capacity],
        }
    }

    /// Live obstacles.
    pub fn len(&self) -> usize {
        self.live.iter().filter(|l| l.is_some()).count()
    }

    /// No live obstacle.
    pub fn is_empty(&self) -> bool {
        self.live.iter().all(Option::is_none)
    }

    /// Add, refresh or (ttl ≤ 0) remove the obstacle of `m`, received at `now_s` \[s\].
    /// Allocates nothing.
    ///
    /// # Errors
    /// [`ObstacleRefusal`]; the table is unchanged.
    pub fn apply(&mut self, m: &ObstacleMsg, now_s: f64) -> Result<(), ObstacleRefusal> {
        let slot = self.live.iter().position(|l| matches!(l, Some((id, _)) if *id == m.id));
        if m.ttl_s <= 0.0 {
            if let Some(s) = slot {
                self.free(s);
            }
            return Ok(());
        }
        let o = obstacle_from_msg(m)?;
        let s = match slot {
            Some(s) => s,
            None => {
                let s = self.live.iter().position(Option::is_none).ok_or(ObstacleRefusal::Full)?;
                self.renewed[s] = true;
                s
            }
        };
        self.live[s] = Some((m.id, now_s + m.ttl_s));
        self.items[s] = o;
        self.used = self.used.max(s + 1);
        self.changed = true;
        Ok(())
    }

    /// Drop obstacles whose time to live has passed at `now_s`; returns how many.
    pub fn expire(&mut self, now_s: f64) -> usize {
        let mut n = 0;
        for s in 0..self.live.len() {
            if matches!(self.live[s], Some((_, t)) if t <= now_s) {
                self.free(s);
                n += 1;
            }
        }
        n
    }

    fn free(&mut self, s: usize) {
        self.live[s] = None;
        self.items[s] = parked();
        while self.used > 0 && self.live[self.used - 1].is_none() {
            self.used -= 1;
        }
        self.changed = true;
    }

    /// The obstacle slots in use (live obstacles and parked holes between them).
    pub fn obstacles(&self) -> &[Obstacle] {
        &self.items[..self.used]
    }

    /// Give the collision model the current obstacles if they changed. Allocates nothing.
    pub fn sync(&mut self, model: &mut CollisionModel) {
        if !self.changed {
            return;
        }
        for s in 0..self.renewed.len() {
            if std::mem::take(&mut self.renewed[s]) {
                model.forget_obstacle(s);
            }
        }
        // The table never holds more than the model's capacity and only valid obstacles.
        let ok = model.set_obstacles(&self.items[..self.used.min(model.max_obstacles())]);
        debug_assert!(ok.is_ok());
        self.changed = false;
    }
}
