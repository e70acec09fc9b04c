//! The damper rows of the slots: one inequality row per slot, written into a buffer or straight
//! into a solver level.

use super::{CONTACTS, CollisionModel, NO_ITEM};
use crate::model::Kinematics;

impl CollisionModel {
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
    pub(super) fn fill_row(&self, kin: &Kinematics, contact: usize, row: &mut [f64]) -> f64 {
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
        // The braking bound is the tighter one only if it allows less than `need`; where it
        // surely allows that much (most rows, far from d_s) it is not computed.
        let need = -st.feed.min(0.0) - lower;
        if need <= 0.0 || self.braking_allows(kin, row, seen - safety, need) {
            return lower;
        }
        match self.braking_bound(kin, row, seen - safety) {
            Some(b) => lower.max(b - st.feed.min(0.0)),
            None => lower,
        }
    }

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
