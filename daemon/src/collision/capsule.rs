//! Capsules and their exact signed distance.
//!
//! A capsule is a segment `[a, b]` plus a radius, in one frame (a link frame for robot bodies,
//! the world frame once posed). `a = b` is a sphere.

use nalgebra::Vector3;

/// A segment `[a, b]` \[m\] and a radius \[m\], in the frame of whoever holds it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Capsule {
    /// First end of the segment \[m\].
    pub a: Vector3<f64>,
    /// Second end of the segment \[m\].
    pub b: Vector3<f64>,
    /// Radius \[m\] (≥ 0).
    pub radius: f64,
}

impl Capsule {
    /// A capsule from its segment and radius.
    pub fn new(a: Vector3<f64>, b: Vector3<f64>, radius: f64) -> Self {
        Self { a, b, radius }
    }

    /// A sphere (zero-length segment).
    pub fn sphere(center: Vector3<f64>, radius: f64) -> Self {
        Self { a: center, b: center, radius }
    }

    /// Volume \[m³\]: cylinder plus two half spheres.
    pub fn volume(&self) -> f64 {
        let r = self.radius;
        std::f64::consts::PI * r * r * ((self.b - self.a).norm() + 4.0 / 3.0 * r)
    }

    /// The capsule moved by a rigid transform (frame change of both ends).
    pub fn transformed(&self, iso: &nalgebra::IsometryMatrix3<f64>) -> Self {
        Self {
            a: iso.transform_point(&self.a.into()).coords,
            b: iso.transform_point(&self.b.into()).coords,
            radius: self.radius,
        }
    }
}

/// Closest points of two segments.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SegmentPoints {
    /// Parameter on segment 1: `p1 = a1 + s (b1 − a1)`, s ∈ [0, 1].
    pub s: f64,
    /// Parameter on segment 2: `p2 = a2 + t (b2 − a2)`, t ∈ [0, 1].
    pub t: f64,
    /// Closest point on segment 1 \[m\].
    pub p1: Vector3<f64>,
    /// Closest point on segment 2 \[m\].
    pub p2: Vector3<f64>,
    /// Their distance \[m\].
    pub distance: f64,
    /// False when the closest points are not unique (overlapping parallel segments): then the
    /// middle of the overlap is returned, which moves continuously with the segments.
    pub unique: bool,
}

/// Signed distance of two capsules with witness points and normal.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Proximity {
    /// Signed distance `D = d − r1 − r2` \[m\] (negative when penetrating; see
    /// [`capsule_distance`] for the crossing case).
    pub distance: f64,
    /// Point on the surface of capsule 1: `p1 + r1 n` \[m\].
    pub witness1: Vector3<f64>,
    /// Point on the surface of capsule 2: `p2 − r2 n` \[m\]; `witness2 − witness1 = D n`.
    pub witness2: Vector3<f64>,
    /// Unit normal from body 1 to body 2: the direction in which D grows.
    pub normal: Vector3<f64>,
    /// Closest point on segment 1 \[m\] (a point of body 1 for its Jacobian).
    pub p1: Vector3<f64>,
    /// Closest point on segment 2 \[m\].
    pub p2: Vector3<f64>,
    /// False when the segments (nearly) touch and the normal was chosen, not measured.
    pub normal_measured: bool,
    /// False when the closest points are not unique (overlapping parallel segments: the middle
    /// of the overlap was taken, see [`SegmentPoints::unique`]).
    pub points_unique: bool,
}

/// Sine² of the angle below which two segments count as parallel (relative to their lengths).
const PARALLEL_SIN2: f64 = 1e-12;

/// Closest points of segments `[a1, b1]` and `[a2, b2]`.
///
/// Exact up to rounding for every configuration: the candidates are the interior stationary
/// point (when the segments are not parallel) and the best point of each of the four edges of
/// the parameter square; the smallest distance wins and two alternating projections polish it
/// (the plain clamping recipe errs by ~2e-9 on near-parallel segments). Degenerate segments
/// (points) and parallel ones are handled explicitly; for overlapping parallel segments the
/// middle of the overlap is returned.
pub fn segment_points(
    a1: &Vector3<f64>,
    b1: &Vector3<f64>,
    a2: &Vector3<f64>,
    b2: &Vector3<f64>,
) -> SegmentPoints {
    let scale = 1.0 + a1.amax().max(b1.amax()).max(a2.amax()).max(b2.amax());
    segment_points_at(a1, b1, a2, b2, scale)
}

/// [`segment_points`] with `scale` = 1 + the largest coordinate given.
#[inline]
fn segment_points_at(
    a1: &Vector3<f64>,
    b1: &Vector3<f64>,
    a2: &Vector3<f64>,
    b2: &Vector3<f64>,
    scale: f64,
) -> SegmentPoints {
    let d1 = b1 - a1;
    let d2 = b2 - a2;
    let r = a1 - a2;
    let aa = d1.dot(&d1);
    let ee = d2.dot(&d2);
    let bb = d1.dot(&d2);
    let cc = d1.dot(&r);
    let ff = d2.dot(&r);
    // Squared distance of the points at (s, t), from the expanded quadratic's terms; each
    // candidate is then compared on the exact difference vector, so nothing cancels.
    let sq = |s: f64, t: f64| (r + d1 * s - d2 * t).norm_squared();
    let done = |s: f64, t: f64, unique: bool| {
        let p1 = a1 + d1 * s;
        let p2 = a2 + d2 * t;
        SegmentPoints { s, t, p1, p2, distance: (p1 - p2).norm(), unique }
    };
    let tiny = (1e-15 * scale) * (1e-15 * scale);
    // Projection of a point onto a segment: the clamped parameter.
    let on1 =
        |p: &Vector3<f64>| if aa > tiny { ((p - a1).dot(&d1) / aa).clamp(0.0, 1.0) } else { 0.0 };
    let on2 =
        |p: &Vector3<f64>| if ee > tiny { ((p - a2).dot(&d2) / ee).clamp(0.0, 1.0) } else { 0.0 };
    if aa <= tiny && ee <= tiny {
        return done(0.0, 0.0, true);
    }
    if aa <= tiny {
        return done(0.0, on2(a1), true);
    }
    if ee <= tiny {
        return done(on1(a2), 0.0, true);
    }
    let denom = aa * ee - bb * bb;
    let parallel = denom <= PARALLEL_SIN2 * aa * ee;
    if !parallel {
        // The interior stationary point, when inside the square, is the minimum of the convex
        // squared distance (its conditioning error in s, t costs only second order).
        let s = (bb * ff - cc * ee) / denom;
        let t = (aa * ff - bb * cc) / denom;
        if (0.0..=1.0).contains(&s) && (0.0..=1.0).contains(&t) {
            return done(s, t, true);
        }
    }
    // Otherwise the minimum is on the boundary: the best point of each edge (exact 1-D
    // minimisations; the plain clamping recipe errs by ~2e-9 on near-parallel segments).
    let cands = [(0.0, on2(a1)), (1.0, on2(b1)), (on1(a2), 0.0), (on1(b2), 1.0)];
    let (mut bs, mut bt, mut bd) = (cands[0].0, cands[0].1, sq(cands[0].0, cands[0].1));
    for &(s, t) in &cands[1..] {
        let d = sq(s, t);
        if d < bd {
            (bs, bt, bd) = (s, t, d);
        }
    }
    if parallel {
        // Where the segments overlap along their direction and the distance is flat across
        // the overlap (parallel up to rounding), take the middle of the overlap: it moves
        // continuously.
        let t0 = (a2 - a1).dot(&d1) / aa;
        let t1 = (b2 - a1).dot(&d1) / aa;
        let (lo, hi) = (t0.min(t1).max(0.0), t0.max(t1).min(1.0));
        if hi - lo > 1e-12 {
            let s = 0.5 * (lo + hi);
            let t = on2(&(a1 + d1 * s));
            let dm = sq(s, t);
            if dm.sqrt() <= bd.sqrt() + 1e-14 * scale {
                return done(s, t, false);
            }
        }
    }
    done(bs, bt, true)
}

/// Signed distance of two capsules (both in the same frame).
///
/// The normal points from capsule 1 to capsule 2. When the segments touch or cross
/// (segment distance ≤ 1e-9 (1 + largest coordinate)) it cannot be measured: it is then the
/// unit vector perpendicular to both segments (or to the one segment, if they are parallel),
/// oriented along `hint` when one is given (the last normal of this pair: the normal then never
/// flips while the bodies pass through each other) and otherwise from capsule 1's centre
/// towards capsule 2's.
///
/// With a `hint`, a measured normal that points against it by more than 90° while the
/// capsules penetrate means the segments have crossed: the normal is kept on the hint's side
/// and the segment distance counts as negative, so D keeps decreasing through the crossing
/// instead of jumping back up. Without a hint D = d − r1 − r2 exactly.
pub fn capsule_distance(c1: &Capsule, c2: &Capsule, hint: Option<&Vector3<f64>>) -> Proximity {
    let scale = 1.0 + c1.a.amax().max(c1.b.amax()).max(c2.a.amax()).max(c2.b.amax());
    let sp = segment_points_at(&c1.a, &c1.b, &c2.a, &c2.b, scale);
    let mut d = sp.distance;
    let (mut normal, measured) = if d > 1e-9 * scale {
        ((sp.p2 - sp.p1) / d, true)
    } else {
        (chosen_normal(c1, c2, hint), false)
    };
    if let Some(h) = hint
        && measured
        && normal.dot(h) < 0.0
        && d < c1.radius + c2.radius
    {
        normal = -normal;
        d = -d;
    }
    let distance = d - c1.radius - c2.radius;
    Proximity {
        distance,
        witness1: sp.p1 + normal * c1.radius,
        witness2: sp.p2 - normal * c2.radius,
        normal,
        p1: sp.p1,
        p2: sp.p2,
        normal_measured: measured,
        points_unique: sp.unique,
    }
}

/// A unit normal for touching or crossing segments: perpendicular to both, oriented by the
/// hint or from centre 1 to centre 2 (then by a fixed axis).
fn chosen_normal(c1: &Capsule, c2: &Capsule, hint: Option<&Vector3<f64>>) -> Vector3<f64> {
    let d1 = c1.b - c1.a;
    let d2 = c2.b - c2.a;
    let cross = d1.cross(&d2);
    let mut n = if cross.norm_squared() > PARALLEL_SIN2 * d1.norm_squared() * d2.norm_squared()
        && cross.norm_squared() > 0.0
    {
        cross.normalize()
    } else {
        // Parallel or degenerate: any direction perpendicular to the longer segment.
        let u = if d1.norm_squared() >= d2.norm_squared() { d1 } else { d2 };
        if u.norm_squared() == 0.0 {
            hint.copied().unwrap_or(Vector3::x())
        } else {
            let pick = if u.x.abs() <= u.y.abs() && u.x.abs() <= u.z.abs() {
                Vector3::x()
            } else if u.y.abs() <= u.z.abs() {
                Vector3::y()
            } else {
                Vector3::z()
            };
            u.cross(&pick).normalize()
        }
    };
    let reference = match hint {
        Some(h) => *h,
        None => {
            let towards = (c2.a + c2.b) * 0.5 - (c1.a + c1.b) * 0.5;
            if towards.norm_squared() > 0.0 { towards } else { Vector3::new(1.0, 1e-3, 1e-6) }
        }
    };
    if n.dot(&reference) < 0.0 {
        n = -n;
    }
    n
}
