//! Live obstacles by id, each with its expiry time.
//!
//! [`ObstacleTable::set`] adds or refreshes the obstacle with its id (world frame) and its
//! expiry; [`ObstacleTable::remove`] removes it. Expired obstacles are dropped by
//! [`ObstacleTable::expire`]. (The clients' messages are checked and turned into these calls
//! by `crate::wire`.) Each obstacle keeps its slot for its whole life
//! (so that the collision model's per-slot hysteresis and normal hints stay with it); a free
//! slot below the highest used one holds a parked, far-away point that the broad phase skips.

use nalgebra::{IsometryMatrix3, Translation3};

use super::{CollisionModel, Obstacle, Shape};

/// Why [`ObstacleTable::set`] refused an obstacle; the table is unchanged.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TableRefusal {
    /// Every slot is taken by a live obstacle.
    Full,
    /// Not a usable obstacle ([`Obstacle::is_valid`]).
    Invalid,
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

    /// Add or refresh the obstacle `id` as `o` (world frame), live until `expires_s` \[s\]: the
    /// table holds only valid obstacles, which the collision model takes as they are.
    /// Allocates nothing.
    ///
    /// # Errors
    /// [`TableRefusal::Invalid`] for an obstacle that is not [`Obstacle::is_valid`],
    /// [`TableRefusal::Full`] for a new id when every slot is live; the
    /// table is unchanged.
    pub fn set(&mut self, id: u32, o: Obstacle, expires_s: f64) -> Result<(), TableRefusal> {
        if !o.is_valid() {
            return Err(TableRefusal::Invalid);
        }
        let s = match self.slot_of(id) {
            Some(s) => s,
            None => {
                let s = self.live.iter().position(Option::is_none).ok_or(TableRefusal::Full)?;
                self.renewed[s] = true;
                s
            }
        };
        self.live[s] = Some((id, expires_s));
        self.items[s] = o;
        self.used = self.used.max(s + 1);
        self.changed = true;
        Ok(())
    }

    /// Remove the obstacle `id` (nothing when there is none). Allocates nothing.
    pub fn remove(&mut self, id: u32) {
        if let Some(s) = self.slot_of(id) {
            self.free(s);
        }
    }

    fn slot_of(&self, id: u32) -> Option<usize> {
        self.live.iter().position(|l| matches!(l, Some((i, _)) if *i == id))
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
