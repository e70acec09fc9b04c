//! The robot's collision model for the control cycle: capsules on links, the self-collision
//! pairs, the obstacles, and a fixed number of damper-row slots.
//!
//! # Contacts: more than one row for a (nearly) parallel pair
//! A pair's distance is the minimum over its segment of a convex function: for a robot capsule
//! (segment `p₁(s) = a₁ + s (b₁ − a₁)`, s ∈ [0, 1]) and a convex body 2, `D(s) = dist(p₁(s),
//! body 2) − r₁` is convex in s, and its minimum D is the pair's distance. One damper row at the
//! minimiser s* bounds `Ḋ(s*)` only. Where D(s) is nearly flat — the segments nearly parallel
//! over an overlap, a capsule lying on a box face — s* jumps from one end of the flat stretch to
//! the other as the angle passes through parallel, and the end the row does not see may approach
//! at any speed: hands side by side crept 10 mm below d_s while the wrists chattered.
//!
//! So every pair has up to three contacts, each with its own distance, hysteresis, normal and
//! row: the minimiser, and the two ends of the stretch where D can be flat, `s_lo` and `s_hi` —
//! for a segment body 2, the overlap of its projection onto segment 1 (clipped to [0, 1]: the
//! minimiser always lies in it); for a box, the whole segment. For a rigid body the velocity of
//! `p₁(s)` is affine in s, and so (the normal fixed, nearly so on a flat stretch) is `Ḋ(s)`:
//! bounding it at both ends bounds it everywhere between them, and the minimiser's row bounds it
//! where D is least. An end contact closer than [`CONTACT_SEPARATION`] to the minimiser (or the
//! two ends to each other) is the same contact and has no row of its own. Two rows that nearly
//! coincide are not the same as one, though: together they also bound how the body turns about
//! the contact (the difference of the rows, over a lever of the separation), a constraint that
//! vanishes abruptly with the second row. So an end contact fades in with its separation σ from
//! the minimiser (and from the other end): its damper sees the distance
//! `D_end + (1 − w(σ)) (d_i − d_s)`, w a smoothstep from 0 at [`CONTACT_SEPARATION`] to 1 at
//! [`CONTACT_FADE`] beyond it. Near the minimiser it is beyond d_i (no row, or one with the
//! loosest bound), from 21 mm on it is a full contact, and its bound is continuous in between:
//! the minimiser's row alone guards the stretch where the two are close. Each end contact's
//! distance is at least the pair's (`D(s_lo), D(s_hi) ≥ D(s*)`), so its row is feasible at
//! q̇ = 0 whenever the pair is beyond d_s, and it only gets a row while within d_i. A sphere has
//! no flat stretch: only the minimiser.

use nalgebra::Vector3;

use super::capsule::{Capsule, Proximity, capsule_distance};
use super::damper::DamperParams;
use super::obstacle::{Obstacle, Shape, obstacle_distance};
use crate::model::{Kinematics, LinkId};

mod contacts;
mod rows;

pub use contacts::{
    CONTACT_FADE, CONTACT_SEPARATION, CONTACTS, capsule_contacts, end_is_distinct, end_weight,
    overlap_on,
};
use contacts::{refresh, refresh_ends};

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

/// Per-contact state of the last cycle (for the status channel and for the rows). A pair's
/// first contact is its minimiser, whose distance is the pair's.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PairStatus {
    /// Signed distance \[m\] (+∞ for an obstacle slot without obstacle). For a pair the broad
    /// phase found far (bounding spheres farther apart than d_i + hysteresis), a lower bound.
    pub distance: f64,
    /// The distance its damper sees \[m\]: `distance`, raised for an end contact that fades in
    /// (see [`end_weight`]). Row slots go to the contacts whose dampers see them nearest.
    pub seen_distance: f64,
    /// Within the influence distance (with hysteresis).
    pub active: bool,
    /// Row slot, if the pair has one this cycle.
    pub slot: Option<u16>,
    /// Lower bound of its row \[m/s\] (when active), before the braking bound (see
    /// [`CollisionModel::set_braking_period`]).
    pub lower: f64,
    /// The obstacle's own approach speed along the normal, taken into `lower` as feed-forward
    /// (0 for a self pair) \[m/s\].
    pub feed: f64,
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
            seen_distance: f64::INFINITY,
            active: false,
            slot: None,
            lower: f64::NEG_INFINITY,
            feed: 0.0,
            proximity: Proximity {
                distance: f64::INFINITY,
                witness1: z,
                witness2: z,
                normal: Vector3::x(),
                p1: z,
                p2: z,
                normal_measured: false,
                points_unique: true,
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
    /// Per item (self pairs first, then body-major (body, obstacle slot) items), its
    /// [`CONTACTS`] contacts: contact `item · CONTACTS + c`.
    status: Vec<PairStatus>,
    slot_item: Vec<u32>,
    candidates: Vec<(f64, u32)>,
    counts: CollisionCounts,
    /// Control period of the braking bound \[s\] (0: no braking bound).
    braking_period: f64,
    /// How far ahead the rows predict the distance \[s\] ([`Self::set_drive_latency`]):
    /// the drives' lag for the robot's own motion, delay + lag for an obstacle's.
    latency: f64,
    obstacle_latency: f64,
    /// The command still acting during `latency` (velocity columns).
    in_flight: Vec<f64>,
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
            status: vec![PairStatus::new(); items * CONTACTS],
            slot_item: vec![NO_ITEM; slots],
            candidates: Vec::with_capacity(items * CONTACTS),
            counts: CollisionCounts::default(),
            braking_period: 0.0,
            latency: 0.0,
            obstacle_latency: 0.0,
            in_flight: Vec::new(),
        }
    }

    /// Bound every row's approach speed also by what the pair can still brake within its
    /// margin to d_s with the joints' acceleration limits, commands held for `period` \[s\]
    /// (0 or less: no such bound). See [`Self::braking_bound`]: a row then keeps
    /// `row · q̇ ≥ max(damper − feed, −b(D − d_s) − min(feed, 0))`, the body's own approach plus
    /// that of an obstacle coming nearer within what the body can brake (a receding obstacle's
    /// speed is not counted on: it may stop at once).
    pub fn set_braking_period(&mut self, period: f64) {
        self.braking_period = if period.is_finite() && period > 0.0 { period } else { 0.0 };
    }

    /// Predict each row's distance to when its command acts before its damper and braking
    /// bound are applied. The drives act on a command `delay` \[s\] after the state it answers
    /// was measured (their transport delay, `control.drive-delay-periods`) and reach it with a
    /// lag `tau` \[s\] (`control.drive-time-constant-s`); until then they still move with the
    /// previous command ([`Self::set_in_flight`]). The controller already solves at the state
    /// moved on by `delay` (the robot's part); here a pair's distance is moved on by the robot's
    /// approach over the lag and the obstacle's over delay and lag:
    /// `ΔD = tau · (row · q̇_prev) + (delay + tau) · feed`. A pair that this brings nearer
    /// (ΔD < 0) has its rows built at `D + ΔD`; one that it moves apart keeps its measured
    /// distance (no credit is taken for the future). `nv`: the velocity columns. Zeros: no
    /// prediction (drives that act on each command within the period). Allocates; call at
    /// set-up.
    pub fn set_drive_latency(&mut self, delay: f64, tau: f64, nv: usize) {
        let ok = |v: f64| if v.is_finite() && v > 0.0 { v } else { 0.0 };
        self.latency = ok(tau);
        self.obstacle_latency = ok(delay) + ok(tau);
        self.in_flight = vec![0.0; nv];
    }

    /// The command the drives still follow during the latency (the previous command; velocity
    /// columns, as many as given to [`Self::set_drive_latency`]). Allocates nothing.
    pub fn set_in_flight(&mut self, command: &[f64]) {
        let n = self.in_flight.len().min(command.len());
        self.in_flight[..n].copy_from_slice(&command[..n]);
    }

    /// The braking bound of a row `row` (Ḋ = row · q̇ + feed) at a margin `margin` = D − d_s
    /// \[m/s\]: −b(margin) with b the discrete braking velocity
    /// ([`crate::limits::braking_velocity`]) at the pair's guaranteed deceleration
    ///
    /// ```text
    /// a_pair = ‖r‖² · min_c (a_c / |r_c|)      (over the joint columns with r_c ≠ 0)
    /// ```
    ///
    /// the change of Ḋ that the joint step Δq̇ = α r with α = min_c a_cΔt/|r_c| gives in one
    /// period divided by Δt: a step inside every joint's acceleration box, so the pair can
    /// brake at least this hard (along r; the optimum over the box, Σ|r_c| a_c, needs every
    /// joint at its limit and is not guaranteed). Where the row's joints have jerk limits,
    /// the braking starts only after their longest acceleration ramp, +a to −a
    /// ([`crate::limits::ramp_periods`]), at the approach speed: b is then
    /// [`crate::limits::braking_velocity_after`] those periods. None when the row
    /// cannot brake at all (a zero row) or no period is set.
    pub fn braking_bound(&self, kin: &Kinematics, row: &[f64], margin: f64) -> Option<f64> {
        if self.braking_period == 0.0 {
            return None;
        }
        let base = kin.nv() - kin.limits().len();
        let dt = self.braking_period;
        let (a_pair, wait) = crate::limits::pair_acceleration(&row[base..], kin.limits(), dt);
        (a_pair > 0.0 && a_pair.is_finite())
            .then(|| -crate::limits::braking_velocity_after(margin, a_pair, dt, wait))
    }

    /// Whether the braking bound of `row` at `margin` surely allows an approach of `need`
    /// \[m/s\] ([`crate::limits::pair_stops_within`]), so that it cannot be the tighter bound
    /// of a row whose damper already asks for that; false where it cannot tell, or no period
    /// is set.
    pub fn braking_allows(&self, kin: &Kinematics, row: &[f64], margin: f64, need: f64) -> bool {
        if self.braking_period == 0.0 {
            return false;
        }
        let base = kin.nv() - kin.limits().len();
        crate::limits::pair_stops_within(
            &row[base..],
            kin.limits(),
            self.braking_period,
            margin,
            need,
        )
    }

    /// The bodies.
    pub fn bodies(&self) -> &[Body] {
        &self.bodies
    }

    /// The self-collision pairs.
    pub fn pairs(&self) -> &[SelfPair] {
        &self.pairs
    }

    /// Status of self pair `i` after the last update (its minimiser: the pair's distance).
    pub fn pair_status(&self, i: usize) -> &PairStatus {
        &self.status[i * CONTACTS]
    }

    /// Contact `c` (0: the minimiser, 1 and 2: the ends of its flat stretch) of self pair `i`.
    pub fn pair_contact(&self, i: usize, c: usize) -> &PairStatus {
        &self.status[i * CONTACTS + c]
    }

    /// Status of (body, obstacle) after the last update (its minimiser).
    pub fn obstacle_status(&self, body: usize, obstacle: usize) -> &PairStatus {
        self.obstacle_contact(body, obstacle, 0)
    }

    /// Contact `c` of (body, obstacle), as [`Self::pair_contact`].
    pub fn obstacle_contact(&self, body: usize, obstacle: usize, c: usize) -> &PairStatus {
        &self.status[(self.pairs.len() + body * self.max_obstacles + obstacle) * CONTACTS + c]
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
        let gone = obstacles.len()..self.obstacles.len();
        self.obstacles.clear();
        self.obstacles.extend_from_slice(obstacles);
        // The slots left empty are reset here, once (updates visit only the filled ones).
        for o in gone {
            self.forget_obstacle(o);
        }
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
            let base = (np + b * self.max_obstacles + o) * CONTACTS;
            self.status[base..base + CONTACTS].fill(PairStatus::new());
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
        let np = self.pairs.len() * CONTACTS;
        let min = |s: &[PairStatus]| {
            s.iter().step_by(CONTACTS).map(|p| p.distance).fold(f64::INFINITY, f64::min)
        };
        (min(&self.status[..np]), min(&self.status[np..]))
    }

    /// Distances of every pair at the kinematics' current configuration, activity with
    /// hysteresis, and the row slots (kept by pairs that stay active, free slots to the new
    /// ones nearest as their dampers see them: a fading end contact by its raised distance).
    /// Allocates nothing.
    pub fn update(&mut self, kin: &Kinematics) -> CollisionCounts {
        for ((w, b), sph) in self.world.iter_mut().zip(&self.bodies).zip(&mut self.spheres) {
            *w = b.local.transformed(kin.link_pose(b.link));
            *sph = ((w.a + w.b) * 0.5, 0.5 * (w.b - w.a).norm() + w.radius);
        }
        let np = self.pairs.len();
        self.candidates.clear();
        let mut counts = CollisionCounts::default();
        for (i, p) in self.pairs.iter().enumerate() {
            let st = &mut self.status[i * CONTACTS..(i + 1) * CONTACTS];
            let (s1, s2) =
                (&self.spheres[usize::from(p.first)], &self.spheres[usize::from(p.second)]);
            let bound = (s1.0 - s2.0).norm() - s1.1 - s2.1;
            if bound > p.params.influence_distance + p.params.hysteresis {
                st.iter_mut().for_each(|c| far(c, bound));
                count(&mut counts, &mut self.candidates, st, i * CONTACTS, &p.params);
                continue;
            }
            let (w1, w2) = (&self.world[usize::from(p.first)], &self.world[usize::from(p.second)]);
            let hint = st[0].hint.then_some(st[0].proximity.normal);
            refresh(&mut st[0], capsule_distance(w1, w2, hint.as_ref()), &p.params);
            let ends = overlap_on(w1, &w2.a, &w2.b);
            refresh_ends(st, w1, ends, &p.params, |c, h| capsule_distance(c, w2, h));
            count(&mut counts, &mut self.candidates, st, i * CONTACTS, &p.params);
        }
        for b in 0..self.bodies.len() {
            // Slots beyond the list hold reset contacts (see `set_obstacles`).
            for (o, ob) in self.obstacles.iter().enumerate() {
                let base = (np + b * self.max_obstacles + o) * CONTACTS;
                let st = &mut self.status[base..base + CONTACTS];
                let bound = (self.spheres[b].0 - ob.pose.translation.vector).norm()
                    - self.spheres[b].1
                    - ob.bounding_radius();
                let pp = &self.obstacle_params;
                if bound > pp.influence_distance + pp.hysteresis {
                    st.iter_mut().for_each(|c| far(c, bound));
                    count(&mut counts, &mut self.candidates, st, base, pp);
                    continue;
                }
                let w = &self.world[b];
                let hint = st[0].hint.then_some(st[0].proximity.normal);
                refresh(&mut st[0], obstacle_distance(w, ob, hint.as_ref()), pp);
                let ends = match ob.shape {
                    Shape::Sphere { .. } => None,
                    Shape::Capsule { half_length, .. } => {
                        let axis = ob.pose.rotation.matrix().column(2) * half_length;
                        let m = ob.pose.translation.vector;
                        overlap_on(w, &(m - axis), &(m + axis))
                    }
                    Shape::Box { .. } => Some((0.0, 1.0)),
                };
                refresh_ends(st, w, ends, pp, |c, h| obstacle_distance(c, ob, h));
                for c in st.iter_mut().filter(|c| c.active) {
                    // Feed-forward: the obstacle's own approach speed along n.
                    c.feed = c.proximity.normal.dot(&ob.velocity_at(&c.proximity.p2));
                    c.lower -= c.feed;
                }
                count(&mut counts, &mut self.candidates, st, base, pp);
            }
        }
        self.assign_slots(counts);
        self.counts
    }

    /// The slot whose contact its damper sees farthest, and that distance (with every slot
    /// taken; `usize::MAX` and −∞ with none).
    fn farthest_holder(&self) -> (usize, f64) {
        self.slot_item
            .iter()
            .enumerate()
            .map(|(s, &it)| (s, self.status[it as usize].seen_distance))
            .fold((usize::MAX, f64::NEG_INFINITY), |a, b| if b.1 > a.1 { b } else { a })
    }

    /// `counts`: the pair counts and active contacts of this update; `candidates`: its active
    /// contacts without a slot last cycle (see [`count`]).
    fn assign_slots(&mut self, mut counts: CollisionCounts) {
        // Slots of pairs that stay active are kept; the others are freed. (Only the contacts
        // in `slot_item` can carry a slot from the last cycle.)
        for s in 0..self.slot_item.len() {
            let item = self.slot_item[s];
            if item == NO_ITEM {
                continue;
            }
            let st = &mut self.status[item as usize];
            st.slot = if st.active { Some(s as u16) } else { None };
            if !st.active {
                self.slot_item[s] = NO_ITEM;
            }
        }
        // New active pairs, nearest first. With every slot taken, only those nearer than the
        // farthest holder can get one (a replacement only brings the farthest nearer).
        let full = self.slot_item.iter().all(|&i| i != NO_ITEM);
        if full {
            let far_held = self.farthest_holder().1;
            self.candidates.retain(|c| c.0 < far_held);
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
                let (s, far) = self.farthest_holder();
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
}

/// Adds the contacts `st` of one item (`first`: its first contact's index) to the counts of
/// an update: pair counts from the minimiser, activity, and the active contacts that held no
/// slot in the last cycle as slot candidates (by the distance their dampers see).
fn count(
    counts: &mut CollisionCounts,
    candidates: &mut Vec<(f64, u32)>,
    st: &[PairStatus],
    first: usize,
    params: &DamperParams,
) {
    if st[0].distance < 0.0 {
        counts.penetrating += 1;
    }
    if st[0].distance < params.safety_distance {
        counts.below_safety += 1;
    }
    for (c, s) in st.iter().enumerate() {
        if s.active {
            counts.active += 1;
            if s.slot.is_none() {
                candidates.push((s.seen_distance, (first + c) as u32));
            }
        }
    }
}

/// A pair the broad phase found beyond its influence: no row, no normal to keep.
fn far(st: &mut PairStatus, bound: f64) {
    st.distance = bound;
    st.seen_distance = bound;
    st.active = false;
    st.lower = f64::NEG_INFINITY;
    st.hint = false;
}

impl SelfPair {
    /// A pair with the default damper.
    pub fn new(first: u16, second: u16) -> Self {
        Self { first, second, params: DamperParams::default() }
    }
}
