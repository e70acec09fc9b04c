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

const NO_ITEM: u32 = u32::MAX;

/// Contacts per pair: the minimiser, then the low and the high end of its flat stretch (see
/// the module docs).
pub const CONTACTS: usize = 3;

/// An end contact closer than this to the minimiser (or the high end to the low one), along
/// segment 1, is the same contact and gets no row of its own \[m\].
pub const CONTACT_SEPARATION: f64 = 1e-3;

/// An end contact fades in over this separation (beyond [`CONTACT_SEPARATION`]) from the
/// minimiser or the other end: its damper sees its distance raised by up to d_i − d_s, all of it
/// at [`CONTACT_SEPARATION`], none from this far on (see the module docs) \[m\].
pub const CONTACT_FADE: f64 = 0.02;

/// How much of an end contact's row is in effect at separation `sep` along segment 1, 0 to 1
/// (a smoothstep from [`CONTACT_SEPARATION`] to [`CONTACT_SEPARATION`] + [`CONTACT_FADE`]).
pub fn end_weight(sep: f64) -> f64 {
    let u = ((sep - CONTACT_SEPARATION) / CONTACT_FADE).clamp(0.0, 1.0);
    u * u * (3.0 - 2.0 * u)
}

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

    /// The row of contact `contact` (of a self pair or a body–obstacle pair) added into `row`
    /// (zeroed by the caller); returns its lower bound.
    fn fill_row(&self, kin: &Kinematics, contact: usize, row: &mut [f64]) -> f64 {
        let st = &self.status[contact];
        let (n, p1, p2) = (st.proximity.normal, st.proximity.p1, st.proximity.p2);
        let item = contact / CONTACTS;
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
        let params = if item < np { &self.pairs[item].params } else { &self.obstacle_params };
        let safety = params.safety_distance;
        // The distance when this command takes effect (see `set_drive_latency`).
        let (mut seen, mut lower) = (st.seen_distance, st.lower);
        if self.obstacle_latency > 0.0 && lower.is_finite() && self.in_flight.len() == row.len() {
            let own = row.iter().zip(&self.in_flight).map(|(r, v)| r * v).sum::<f64>();
            let change = self.latency * own + self.obstacle_latency * st.feed;
            if change < 0.0 {
                seen += change;
                lower = params.lower_bound(seen) - st.feed;
            }
        }
        // The damper: Ḋ = row · q̇ + feed ≥ its bound (st.lower = bound − feed). The braking
        // bound: the body's own approach (row · q̇), plus the speed of an obstacle that comes
        // nearer (feed < 0), within what the body can still brake before d_s. A receding
        // obstacle (feed > 0) does not count: it may stop at once, and a body that followed it
        // faster than it can brake would go through d_s.
        match self.braking_bound(kin, row, seen - safety) {
            Some(b) => lower.max(b - st.feed.min(0.0)),
            None => lower,
        }
    }
}

/// The parameters `[s_lo, s_hi]` of segment 1 (`c`'s) onto which the segment `a2 b2`
/// projects, clipped to [0, 1] (None for a point segment 1). The minimiser of the two segments'
/// distance lies in it.
pub fn overlap_on(c: &Capsule, a2: &Vector3<f64>, b2: &Vector3<f64>) -> Option<(f64, f64)> {
    let d = c.b - c.a;
    let l2 = d.norm_squared();
    if l2 == 0.0 {
        return None;
    }
    let (t0, t1) = ((a2 - c.a).dot(&d) / l2, (b2 - c.a).dot(&d) / l2);
    Some((t0.min(t1).clamp(0.0, 1.0), t0.max(t1).clamp(0.0, 1.0)))
}

/// The end contacts `st[1]`, `st[2]` of a pair whose minimiser `st[0]` is up to date: the
/// points of segment 1 at `ends` (as spheres of capsule 1's radius, against body 2 by `dist`),
/// each only where it is a contact of its own (see [`CONTACT_SEPARATION`]).
fn refresh_ends(
    st: &mut [PairStatus],
    c1: &Capsule,
    ends: Option<(f64, f64)>,
    params: &DamperParams,
    dist: impl Fn(&Capsule, Option<&Vector3<f64>>) -> Proximity,
) {
    let d = c1.b - c1.a;
    let len = d.norm();
    let (Some((lo, hi)), true) = (ends, len > 0.0) else {
        st[1..].fill(PairStatus::new());
        return;
    };
    let mut s_min = ((st[0].proximity.p1 - c1.a).dot(&d) / (len * len)).clamp(0.0, 1.0);
    if !st[0].proximity.points_unique {
        // Parallel and overlapping: every point of the overlap is a minimiser. The minimiser's
        // row goes to the low end (which then has none of its own): the rows stay at the two
        // ends as the pair turns through parallel.
        let hint = st[0].hint.then_some(st[0].proximity.normal);
        let prox = dist(&Capsule::sphere(c1.a + d * lo, c1.radius), hint.as_ref());
        refresh(&mut st[0], prox, params);
        s_min = lo;
    }
    for (c, s) in [(1, lo), (2, hi)] {
        if !end_is_distinct(c, s, s_min, (lo, hi), len) {
            st[c] = PairStatus::new();
            continue;
        }
        let hint = st[c].hint.then_some(st[c].proximity.normal);
        let prox = dist(&Capsule::sphere(c1.a + d * s, c1.radius), hint.as_ref());
        let sep = (s - s_min).abs().min(if c == 2 { hi - lo } else { f64::INFINITY }) * len;
        let raise = (1.0 - end_weight(sep)) * (params.influence_distance - params.safety_distance);
        refresh_raised(&mut st[c], prox, params, raise);
    }
}

/// Whether end contact `c` (1: low, 2: high) at parameter `s` of a segment of length `len`
/// is a contact of its own: farther than [`CONTACT_SEPARATION`] from the minimiser at `s_min`,
/// and the high end also from the low one.
pub fn end_is_distinct(c: usize, s: f64, s_min: f64, (lo, hi): (f64, f64), len: f64) -> bool {
    (s - s_min).abs() * len > CONTACT_SEPARATION && (c == 1 || (hi - lo) * len > CONTACT_SEPARATION)
}

/// The contacts of two capsules (capsule 1 a robot body, capsule 2 either), as the cycle makes
/// them without hints: the minimiser, then the low and high ends of the overlap where they are
/// contacts of their own (None otherwise), each with its parameter on segment 1.
pub fn capsule_contacts(c1: &Capsule, c2: &Capsule) -> [Option<(f64, Proximity)>; CONTACTS] {
    let mut main = capsule_distance(c1, c2, None);
    let d = c1.b - c1.a;
    let len = d.norm();
    let mut out = [None; CONTACTS];
    let mut s_min =
        if len > 0.0 { ((main.p1 - c1.a).dot(&d) / (len * len)).clamp(0.0, 1.0) } else { 0.0 };
    let overlap = overlap_on(c1, &c2.a, &c2.b).filter(|_| len > 0.0);
    if let (false, Some((lo, _))) = (main.points_unique, overlap) {
        main = capsule_distance(&Capsule::sphere(c1.a + d * lo, c1.radius), c2, None);
        s_min = lo;
    }
    out[0] = Some((s_min, main));
    if let Some((lo, hi)) = overlap {
        for (c, s) in [(1, lo), (2, hi)] {
            if end_is_distinct(c, s, s_min, (lo, hi), len) {
                let pt = Capsule::sphere(c1.a + d * s, c1.radius);
                out[c] = Some((s, capsule_distance(&pt, c2, None)));
            }
        }
    }
    out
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
    refresh_raised(st, prox, params, 0.0);
}

/// [`refresh`] with the damper seeing the distance raised by `raise` (a fading end contact).
fn refresh_raised(st: &mut PairStatus, prox: Proximity, params: &DamperParams, raise: f64) {
    let was = st.active;
    let seen = prox.distance + raise;
    st.proximity = prox;
    st.distance = prox.distance;
    st.seen_distance = seen;
    st.active = params.is_active(seen, was);
    st.lower = if st.active { params.lower_bound(seen) } else { f64::NEG_INFINITY };
    st.feed = 0.0;
    // Keep orienting by the last normal while the pair is near; forget it when it is far.
    st.hint = prox.distance < params.influence_distance + params.hysteresis;
}

impl SelfPair {
    /// A pair with the default damper.
    pub fn new(first: u16, second: u16) -> Self {
        Self { first, second, params: DamperParams::default() }
    }
}
