//! External obstacles in the world frame: spheres, capsules and boxes, each with a velocity.
//!
//! Sphere and capsule obstacles use the exact capsule distance. A box uses the exact point–box
//! signed distance minimised along the robot capsule's segment, in closed form (a convex
//! piecewise quadratic outside the box, a convex piecewise-linear max inside: see
//! `segment_box_parameter`): 0.13 µs, exact, against parry's GJK at 1.4 µs with a 1.3e-5 m
//! tolerance (NOTES.md §6.3), so parry is not needed for these shapes.

use nalgebra::{IsometryMatrix3, Vector3};

use super::capsule::{Capsule, Proximity, capsule_distance};

/// Shape of an obstacle, in its own frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Shape {
    /// A sphere about the frame origin.
    Sphere {
        /// Radius \[m\].
        radius: f64,
    },
    /// A capsule along the frame's z axis, centred on the origin.
    Capsule {
        /// Half the segment length \[m\].
        half_length: f64,
        /// Radius \[m\].
        radius: f64,
    },
    /// A box centred on the origin, aligned with the frame's axes.
    Box {
        /// Half extents along x, y, z \[m\].
        half_extents: Vector3<f64>,
    },
}

/// An obstacle: shape, pose and velocity, all in the world frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Obstacle {
    /// The shape in the obstacle frame.
    pub shape: Shape,
    /// World-from-obstacle pose.
    pub pose: IsometryMatrix3<f64>,
    /// Velocity of the obstacle frame's origin, world axes \[m/s\].
    pub linear_velocity: Vector3<f64>,
    /// Angular velocity, world axes \[rad/s\].
    pub angular_velocity: Vector3<f64>,
}

impl Obstacle {
    /// A resting obstacle.
    pub fn fixed(shape: Shape, pose: IsometryMatrix3<f64>) -> Self {
        Self { shape, pose, linear_velocity: Vector3::zeros(), angular_velocity: Vector3::zeros() }
    }

    /// Radius of a sphere about the frame origin that contains the shape \[m\].
    pub fn bounding_radius(&self) -> f64 {
        match self.shape {
            Shape::Sphere { radius } => radius,
            Shape::Capsule { half_length, radius } => half_length + radius,
            Shape::Box { half_extents } => half_extents.norm(),
        }
    }

    /// Velocity of the obstacle's material point at world position `p` \[m/s\].
    pub fn velocity_at(&self, p: &Vector3<f64>) -> Vector3<f64> {
        self.linear_velocity + self.angular_velocity.cross(&(p - self.pose.translation.vector))
    }

    /// True when every number is finite and every size is non-negative (finite radii and
    /// extents).
    pub fn is_valid(&self) -> bool {
        let finite = |v: &Vector3<f64>| v.iter().all(|x| x.is_finite());
        let shape_ok = match self.shape {
            Shape::Sphere { radius } => radius.is_finite() && radius >= 0.0,
            Shape::Capsule { half_length, radius } => {
                half_length.is_finite() && half_length >= 0.0 && radius.is_finite() && radius >= 0.0
            }
            Shape::Box { half_extents } => finite(&half_extents) && half_extents.min() >= 0.0,
        };
        shape_ok
            && finite(&self.pose.translation.vector)
            && self.pose.rotation.matrix().iter().all(|x| x.is_finite())
            && finite(&self.linear_velocity)
            && finite(&self.angular_velocity)
    }
}

/// Signed distance from a robot capsule (world frame; body 1) to an obstacle (body 2).
/// Same conventions as [`capsule_distance`]: the normal points from the capsule to the
/// obstacle and `hint` (the pair's last normal) keeps it on one side through a crossing.
pub fn obstacle_distance(c: &Capsule, o: &Obstacle, hint: Option<&Vector3<f64>>) -> Proximity {
    match o.shape {
        Shape::Sphere { radius } => {
            capsule_distance(c, &Capsule::sphere(o.pose.translation.vector, radius), hint)
        }
        Shape::Capsule { half_length, radius } => {
            let axis = o.pose.rotation.matrix().column(2) * half_length;
            let m = o.pose.translation.vector;
            capsule_distance(c, &Capsule::new(m - axis, m + axis, radius), hint)
        }
        Shape::Box { half_extents } => capsule_box(c, &o.pose, &half_extents, hint),
    }
}

/// Signed distance of point `p` (box frame) to the box of half extents `h`, with the
/// closest surface point and the outward direction there (the direction of growing distance).
fn point_box(p: &Vector3<f64>, h: &Vector3<f64>) -> (f64, Vector3<f64>, Vector3<f64>) {
    let q = p.abs() - h;
    if q.max() > 0.0 {
        let c = Vector3::new(p.x.clamp(-h.x, h.x), p.y.clamp(-h.y, h.y), p.z.clamp(-h.z, h.z));
        let d = (p - c).norm();
        let out = if d > 0.0 { (p - c) / d } else { Vector3::zeros() };
        (d, c, out)
    } else {
        // Inside: the nearest face.
        let i = q.imax();
        let sign = if p[i] >= 0.0 { 1.0 } else { -1.0 };
        let mut c = *p;
        c[i] = sign * h[i];
        let mut out = Vector3::zeros();
        out[i] = sign;
        (q[i], c, out)
    }
}

/// The parameter t ∈ [0, 1] of the point of segment a–b (box frame) with the smallest signed
/// distance to the box of half extents `h`, exactly.
///
/// Outside the box the squared distance along the segment is a convex piecewise quadratic,
/// with breaks where a coordinate crosses a slab boundary (at most 6): minimised in closed form
/// on each piece. Where the segment enters the box, the signed distance is the convex
/// piecewise-linear max_i(|p_i| − h_i) on the chord inside: its minimum is at an end of the
/// chord, where a coordinate crosses 0, or where two terms cross; all are evaluated.
fn segment_box_parameter(a: &Vector3<f64>, b: &Vector3<f64>, h: &Vector3<f64>) -> f64 {
    if a == b {
        return 0.0; // a point (the end contacts of a body against a box)
    }
    let d = b - a;
    let at = |t: f64| a + d * t;
    // The chord inside the closed box (slab method).
    let (mut t_in, mut t_out) = (0.0f64, 1.0f64);
    for i in 0..3 {
        if d[i] == 0.0 {
            if a[i].abs() > h[i] {
                t_in = 1.0;
                t_out = 0.0;
            }
        } else {
            let (t1, t2) = ((-h[i] - a[i]) / d[i], (h[i] - a[i]) / d[i]);
            t_in = t_in.max(t1.min(t2));
            t_out = t_out.min(t1.max(t2));
        }
    }
    if t_in <= t_out {
        let sd = |t: f64| {
            let p = at(t);
            (0..3).map(|i| p[i].abs() - h[i]).fold(f64::NEG_INFINITY, f64::max)
        };
        let (mut best, mut best_sd) = (t_in, sd(t_in));
        let mut try_t = |t: f64| {
            if t >= t_in && t <= t_out {
                let v = sd(t);
                if v < best_sd {
                    (best, best_sd) = (t, v);
                }
            }
        };
        try_t(t_out);
        for i in 0..3 {
            if d[i] != 0.0 {
                try_t(-a[i] / d[i]);
            }
            for j in i + 1..3 {
                // ±p_i − h_i = ±p_j − h_j, linear in t for each sign pair.
                for (si, sj) in [(1.0, 1.0), (1.0, -1.0), (-1.0, 1.0), (-1.0, -1.0)] {
                    let slope = si * d[i] - sj * d[j];
                    if slope != 0.0 {
                        try_t((h[i] - h[j] - si * a[i] + sj * a[j]) / slope);
                    }
                }
            }
        }
        return best;
    }
    // Outside all along: breaks of the piecewise quadratic, sorted.
    let mut breaks = [0.0f64; 8];
    let mut n = 0;
    breaks[n] = 0.0;
    n += 1;
    for i in 0..3 {
        if d[i] != 0.0 {
            for s in [-1.0, 1.0] {
                let t = (s * h[i] - a[i]) / d[i];
                if t > 0.0 && t < 1.0 {
                    breaks[n] = t;
                    n += 1;
                }
            }
        }
    }
    breaks[n] = 1.0;
    n += 1;
    breaks[..n].sort_unstable_by(f64::total_cmp);
    let g = |t: f64| {
        let p = at(t);
        (0..3).map(|i| (p[i].abs() - h[i]).max(0.0).powi(2)).sum::<f64>()
    };
    let (mut best, mut best_g) = (0.0, g(0.0));
    for w in breaks[..n].windows(2) {
        let (t0, t1) = (w[0], w[1]);
        let pm = at(0.5 * (t0 + t1));
        // On this piece each axis is above, below or inside its slab: Σ (a_i + d_i t − s_i h_i)².
        let (mut qa, mut qb) = (0.0, 0.0);
        for i in 0..3 {
            let s = if pm[i] > h[i] {
                1.0
            } else if pm[i] < -h[i] {
                -1.0
            } else {
                continue;
            };
            qa += d[i] * d[i];
            qb += 2.0 * d[i] * (a[i] - s * h[i]);
        }
        let t = if qa > 0.0 { (-qb / (2.0 * qa)).clamp(t0, t1) } else { t0 };
        for c in [t, t0, t1] {
            let v = g(c);
            if v < best_g {
                (best, best_g) = (c, v);
            }
        }
    }
    best
}

fn capsule_box(
    cap: &Capsule,
    pose: &IsometryMatrix3<f64>,
    h: &Vector3<f64>,
    hint: Option<&Vector3<f64>>,
) -> Proximity {
    let inv = pose.inverse();
    let a = inv.transform_point(&cap.a.into()).coords;
    let b = inv.transform_point(&cap.b.into()).coords;
    let t = segment_box_parameter(&a, &b, h);
    let p = a + (b - a) * t;
    let (sd, c, out) = point_box(&p, h);
    let rot = pose.rotation.matrix();
    // Normal from the capsule to the box: against the box's outward direction at p.
    let mut n = -(rot * out);
    let measured = n.norm_squared() > 0.5;
    if !measured {
        // p on the surface exactly: the face normal of the nearest face, or the hint.
        n = hint.copied().unwrap_or_else(|| {
            let q = p.abs() - h;
            let i = q.imax();
            let mut e = Vector3::zeros();
            e[i] = if p[i] >= 0.0 { -1.0 } else { 1.0 };
            rot * e
        });
    }
    let pw = pose.transform_point(&p.into()).coords;
    let cw = pose.transform_point(&c.into()).coords;
    Proximity {
        distance: sd - cap.radius,
        witness1: pw + n * cap.radius,
        witness2: cw,
        normal: n,
        p1: pw,
        p2: cw,
        normal_measured: measured,
        points_unique: true,
    }
}
