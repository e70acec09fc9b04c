//! The robot's collision model for the control cycle: capsules on links, the self-collision
//! pairs, the obstacles, and a fixed number of damper-row slots.

use nalgebra::Vector3;

use super::capsule::{Capsule, Proximity, capsule_distance};
use super::damper::DamperParams;
use super::obstacle::{Obstacle, obstacle_distance};
use crate::model::{Kinematics, LinkId};

const NO_ITEM: u32 = u32::MAX;

/// A capsule fixed in a link frame.
#[derive(Debug, Clone, PartialEq)]
pub struct Body {
    /// Name (from the configuration).
    pub name: String,
    /// The link that carries it.
    pub link: LinkId,
    /// The capsule in the link frame.
    pub local: Capsule,
}

/// A self-collision pair: indices into the bodies, and its damper.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SelfPair {
    /// Body 1.
    pub first: u16,
    /// Body 2.
    pub second: u16,
    /// Damper parameters.
    pub params: DamperParams,
}

/// Per-pair state of the last cycle (for the status channel and for the rows).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PairStatus {
    /// Signed distance \[m\] (+∞ for an obstacle slot without obstacle). For a pair the broad
    /// phase found far (bounding spheres farther apart than d_i + hysteresis), a lower bound.
    pub distance: f64,
    /// Within the influence distance (with hysteresis).
    pub active: bool,
    /// Row slot, if the pair has one this cycle.
    pub slot: Option<u16>,
    /// Lower bound of its row \[m/s\] (when active).
    pub lower: f64,
    /// Closest points and normal of the last distance query.
    pub proximity: Proximity,
    /// Whether `proximity.normal` may orient the next query.
    hint: bool,
}

impl PairStatus {
    fn new() -> Self {
        let z = Vector3::zeros();
        Self {
            distance: f64::INFINITY,
            active: false,
            slot: None,
            lower: f64::NEG_INFINITY,
            proximity: Proximity {
                distance: f64::INFINITY,
                witness1: z,
                witness2: z,
                normal: Vector3::x(),
                p1: z,
                p2: z,
                normal_measured: false,
            },
            hint: false,
        }
    }
}

/// Counts of the last [`CollisionModel::update`].
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct CollisionCounts {
    /// Pairs within their influence distance.
    pub active: u32,
    /// Of those, the ones that got a row slot.
    pub rows: u32,
    /// Active pairs left without a row (more active pairs than slots; the nearest win).
    pub dropped: u32,
    /// Pairs closer than their safety distance.
    pub below_safety: u32,
    /// Pairs in penetration (D < 0).
    pub penetrating: u32,
}

/// Why an obstacle list was refused.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ObstacleError {
    /// More obstacles than the capacity.
    TooMany,
    /// A non-finite number or a negative size.
    Invalid,
}

/// Bodies, pairs, obstacles and row slots; everything preallocated by [`CollisionModel::new`].
#[derive(Debug, Clone)]
pub struct CollisionModel {
    bodies: Vec<Body>,
    world: Vec<Capsule>,
    /// Bounding sphere (centre, radius) of each world capsule.
    spheres: Vec<(Vector3<f64>, f64)>,
    pairs: Vec<SelfPair>,
    obstacle_params: DamperParams,
    obstacles: Vec<Obstacle>,
    max_obstacles: usize,
    /// Self pairs first, then body-major (body, obstacle slot) items.
    status: Vec<PairStatus>,
    slot_item: Vec<u32>,
    candidates: Vec<(f64, u32)>,
    counts: CollisionCounts,
}

impl CollisionModel {
    /// A model with `bodies`, self-collision `pairs`, room for `max_obstacles` obstacles
    /// (damped with `obstacle_params`) and `slots` damper rows.
    ///
    /// # Panics
    /// If a pair names a body out of range (the configuration layer checks before).
    pub fn new(
        bodies: Vec<Body>,
        pairs: Vec<SelfPair>,
        max_obstacles: usize,
        obstacle_params: DamperParams,
        slots: usize,
    ) -> Self {
        for p in &pairs {
            assert!(usize::from(p.first.max(p.second)) < bodies.len(), "pair body out of range");
        }
        let items = pairs.len() + bodies.len() * max_obstacles;
        Self {
            world: bodies.iter().map(|b| b.local).collect(),
            spheres: vec![(Vector3::zeros(), 0.0); bodies.len()],
            bodies,
            pairs,
            obstacle_params,
            obstacles: Vec::with_capacity(max_obstacles),
            max_obstacles,
            status: vec![PairStatus::new(); items],
            slot_item: vec![NO_ITEM; slots],
            candidates: Vec::with_capacity(items),
            counts: CollisionCounts::default(),
        }
    }

    /// The bodies.
    pub fn bodies(&self) -> &[Body] {
        &self.bodies
    }

    /// The self-collision pairs.
    pub fn pairs(&self) -> &[SelfPair] {
        &self.pairs
    }

    /// Status of self pair `i` after the last update.
    pub fn pair_status(&self, i: usize) -> &PairStatus {
        &self.status[i]
    }

    /// Status of (body, obstacle) after the last update.
    pub fn obstacle_status(&self, body: usize, obstacle: usize) -> &PairStatus {
        &self.status[self.pairs.len() + body * self.max_obstacles + obstacle]
    }

    /// Number of row slots.
    pub fn slots(&self) -> usize {
        self.slot_item.len()
    }

    /// Counts of the last update.
    pub fn counts(&self) -> CollisionCounts {
        self.counts
    }

    /// Body `i` in the world frame after the last update.
    pub fn world_capsule(&self, i: usize) -> &Capsule {
        &self.world[i]
    }

    /// Replace the obstacles (world frame). Allocates nothing.
    ///
    /// # Errors
    /// [`ObstacleError`]; the previous obstacles are kept.
    pub fn set_obstacles(&mut self, obstacles: &[Obstacle]) -> Result<(), ObstacleError> {
        if obstacles.len() > self.max_obstacles {
            return Err(ObstacleError::TooMany);
        }
        if !obstacles.iter().all(Obstacle::is_valid) {
            return Err(ObstacleError::Invalid);
        }
        self.obstacles.clear();
        self.obstacles.extend_from_slice(obstacles);
        Ok(())
    }

    /// Forget what the last updates learnt about obstacle slot `o` (activity, hysteresis,
    /// the normal hint), for a slot that now holds another obstacle. Allocates nothing.
    pub fn forget_obstacle(&mut self, o: usize) {
        if o >= self.max_obstacles {
            return;
        }
        let np = self.pairs.len();
        for b in 0..self.bodies.len() {
            self.status[np + b * self.max_obstacles + o] = PairStatus::new();
        }
    }

    /// The damper parameters of robot–obstacle pairs.
    pub fn obstacle_params(&self) -> DamperParams {
        self.obstacle_params
    }

    /// Capacity for obstacles.
    pub fn max_obstacles(&self) -> usize {
        self.max_obstacles
    }

    /// Smallest signed distance of a self pair and of a robot–obstacle item after the last
    /// update \[m\] (+∞ when there is none; a lower bound for pairs the broad phase skipped).
    pub fn min_distances(&self) -> (f64, f64) {
        let np = self.pairs.len();
        let min = |s: &[PairStatus]| s.iter().map(|p| p.distance).fold(f64::INFINITY, f64::min);
        (min(&self.status[..np]), min(&self.status[np..]))
    }

    /// Distances of every pair at the kinematics' current configuration, activity with
    /// hysteresis, and the row slots (kept by pairs that stay active, free slots to the
    /// nearest new ones). Allocates nothing.
    pub fn update(&mut self, kin: &Kinematics) -> CollisionCounts {
        for ((w, b), sph) in self.world.iter_mut().zip(&self.bodies).zip(&mut self.spheres) {
            *w = b.local.transformed(kin.link_pose(b.link));
            *sph = ((w.a + w.b) * 0.5, 0.5 * (w.b - w.a).norm() + w.radius);
        }
        let np = self.pairs.len();
        for (i, p) in self.pairs.iter().enumerate() {
            let st = &mut self.status[i];
            let (s1, s2) =
                (&self.spheres[usize::from(p.first)], &self.spheres[usize::from(p.second)]);
            let bound = (s1.0 - s2.0).norm() - s1.1 - s2.1;
            if bound > p.params.influence_distance + p.params.hysteresis {
                far(st, bound);
                continue;
            }
            let hint = st.hint.then_some(st.proximity.normal);
            let prox = capsule_distance(
                &self.world[usize::from(p.first)],
                &self.world[usize::from(p.second)],
                hint.as_ref(),
            );
            refresh(st, prox, &p.params);
        }
        let no = self.obstacles.len();
        for b in 0..self.bodies.len() {
            for o in 0..self.max_obstacles {
                let st = &mut self.status[np + b * self.max_obstacles + o];
                if o >= no {
                    *st = PairStatus::new();
                    continue;
                }
                let ob = &self.obstacles[o];
                let bound = (self.spheres[b].0 - ob.pose.translation.vector).norm()
                    - self.spheres[b].1
                    - ob.bounding_radius();
                let pp = &self.obstacle_params;
                if bound > pp.influence_distance + pp.hysteresis {
                    far(st, bound);
                    continue;
                }
                let hint = st.hint.then_some(st.proximity.normal);
                let prox = obstacle_distance(&self.world[b], ob, hint.as_ref());
                refresh(st, prox, &self.obstacle_params);
                if st.active {
                    // Feed-forward: the obstacle's own approach speed along n.
                    st.lower -= prox.normal.dot(&self.obstacles[o].velocity_at(&prox.p2));
                }
            }
        }
        self.assign_slots();
        self.counts
    }

    fn params_of(&self, item: usize) -> &DamperParams {
        if item < self.pairs.len() { &self.pairs[item].params } else { &self.obstacle_params }
    }

    fn assign_slots(&mut self) {
        // Slots of pairs that stay active are kept; the others are freed.
        for s in 0..self.slot_item.len() {
            let item = self.slot_item[s];
            if item != NO_ITEM && !self.status[item as usize].active {
                self.slot_item[s] = NO_ITEM;
            }
        }
        for st in &mut self.status {
            st.slot = None;
        }
        for (s, &item) in self.slot_item.iter().enumerate() {
            if item != NO_ITEM {
                self.status[item as usize].slot = Some(s as u16);
            }
        }
        // New active pairs, nearest first.
        self.candidates.clear();
        let mut counts = CollisionCounts::default();
        for (i, st) in self.status.iter().enumerate() {
            if st.active {
                counts.active += 1;
                if st.slot.is_none() {
                    self.candidates.push((st.distance, i as u32));
                }
            }
            if st.distance < 0.0 {
                counts.penetrating += 1;
            }
        }
        for (i, st) in self.status.iter().enumerate() {
            if st.distance < self.params_of(i).safety_distance {
                counts.below_safety += 1;
            }
        }
        self.candidates.sort_unstable_by(|a, b| a.0.total_cmp(&b.0));
        let mut free = 0usize;
        for k in 0..self.candidates.len() {
            let (d, item) = self.candidates[k];
            while free < self.slot_item.len() && self.slot_item[free] != NO_ITEM {
                free += 1;
            }
            let slot = if free < self.slot_item.len() {
                Some(free)
            } else {
                // All slots taken: replace the farthest holder if this pair is nearer.
                let (s, far) = self
                    .slot_item
                    .iter()
                    .enumerate()
                    .map(|(s, &it)| (s, self.status[it as usize].distance))
                    .fold((usize::MAX, f64::NEG_INFINITY), |a, b| if b.1 > a.1 { b } else { a });
                if s == usize::MAX || far <= d {
                    // Candidates come nearest first: no later one can replace either.
                    break;
                }
                Some(s)
            };
            if let Some(s) = slot {
                let old = self.slot_item[s];
                if old != NO_ITEM {
                    self.status[old as usize].slot = None;
                }
                self.slot_item[s] = item;
                self.status[item as usize].slot = Some(s as u16);
            }
        }
        counts.rows = self.slot_item.iter().filter(|&&i| i != NO_ITEM).count() as u32;
        counts.dropped = counts.active - counts.rows;
        self.counts = counts;
    }

    /// The damper rows of the last update into `rows` (slot-major, `slots × nv`, over q̇ in
    /// the kinematics' velocity columns) with bounds `lo`/`hi` (hi = +∞). A free slot gets a
    /// zero row with infinite bounds (a row the solver never activates). Allocates nothing.
    ///
    /// # Panics
    /// If the buffers do not match `slots` and `nv`.
    pub fn write_rows(&self, kin: &Kinematics, rows: &mut [f64], lo: &mut [f64], hi: &mut [f64]) {
        let nv = kin.nv();
        let ns = self.slot_item.len();
        assert!(rows.len() == ns * nv && lo.len() == ns && hi.len() == ns, "row buffers");
        for (s, &item) in self.slot_item.iter().enumerate() {
            let row = &mut rows[s * nv..(s + 1) * nv];
            row.fill(0.0);
            hi[s] = f64::INFINITY;
            if item == NO_ITEM {
                lo[s] = f64::NEG_INFINITY;
                continue;
            }
            lo[s] = self.fill_row(kin, item as usize, row);
        }
    }

    /// The row of item `item` (self pair or body–obstacle pair) added into `row` (zeroed by
    /// the caller); returns its lower bound.
    fn fill_row(&self, kin: &Kinematics, item: usize, row: &mut [f64]) -> f64 {
        let st = &self.status[item];
        let (n, p1, p2) = (st.proximity.normal, st.proximity.p1, st.proximity.p2);
        let np = self.pairs.len();
        if item < np {
            let p = &self.pairs[item];
            // Ḋ = nᵀ (J₂(p₂) − J₁(p₁)) q̇
            kin.add_directional_row(self.bodies[usize::from(p.second)].link, &p2, &n, 1.0, row);
            kin.add_directional_row(self.bodies[usize::from(p.first)].link, &p1, &n, -1.0, row);
        } else {
            let b = (item - np) / self.max_obstacles;
            kin.add_directional_row(self.bodies[b].link, &p1, &n, -1.0, row);
        }
        st.lower
    }
}

/// A pair the broad phase found beyond its influence: no row, no normal to keep.
fn far(st: &mut PairStatus, bound: f64) {
    st.distance = bound;
    st.active = false;
    st.lower = f64::NEG_INFINITY;
    st.hint = false;
}

impl CollisionModel {
    /// As [`Self::write_rows`], straight into rows `first..first + slots` of a solver level
    /// (the caller shapes that level with at least [`Self::slots`] rows; the solver's n must
    /// be the kinematics' nv). Allocates nothing.
    ///
    /// # Panics
    /// If the rows do not exist or n ≠ nv.
    pub fn write_rows_into(&self, kin: &Kinematics, hqp: &mut crate::solver::Hqp, first: usize) {
        let nv = kin.nv();
        assert_eq!(hqp.n(), nv, "solver variables must be the velocity columns");
        for (s, &item) in self.slot_item.iter().enumerate() {
            let j = first + s;
            let row = hqp.row_mut(j);
            row.fill(0.0);
            if item == NO_ITEM {
                hqp.set_bounds(j, f64::NEG_INFINITY, f64::INFINITY);
                continue;
            }
            let lower = self.fill_row(kin, item as usize, row);
            hqp.set_bounds(j, lower, f64::INFINITY);
        }
    }
}

fn refresh(st: &mut PairStatus, prox: Proximity, params: &DamperParams) {
    let was = st.active;
    st.proximity = prox;
    st.distance = prox.distance;
    st.active = params.is_active(prox.distance, was);
    st.lower = if st.active { params.lower_bound(prox.distance) } else { f64::NEG_INFINITY };
    // Keep orienting by the last normal while the pair is near; forget it when it is far.
    st.hint = prox.distance < params.influence_distance + params.hysteresis;
}

impl SelfPair {
    /// A pair with the default damper.
    pub fn new(first: u16, second: u16) -> Self {
        Self { first, second, params: DamperParams::default() }
    }
}
