//! Level 0, the hard limits: the joint velocities a drive can follow from where it is.
//!
//! Per joint, with the previous command u (the velocity held during the last period), the
//! period Δt and the joint's limits, the box of the next command v is
//!
//! ```text
//! [−v_max, v_max] ∩ [u − aΔt, u + aΔt] ∩ [−b(q − lower), b(upper − q)]
//! ```
//!
//! velocity limit ∩ acceleration limit ∩ position viability: b(r) is the largest velocity from
//! which the joint, still braking at its acceleration limit, stops within the room r to its
//! position limit.
//!
//! ## The discrete braking bound
//!
//! A command holds for one period. From v ≥ 0 the hardest stop is the sequence
//! v, v − aΔt, v − 2aΔt, … while positive, each for one period: the joint travels
//!
//! ```text
//! D(v) = Δt · Σ_{k≥0} max(v − k·aΔt, 0)
//! ```
//!
//! (the current period included). With h = aΔt² and v = (m + f)·aΔt, m an integer ≥ 0 and
//! f ∈ [0, 1): the terms k = 0..m are positive and D(v) = h·(m(m+1)/2 + (m+1)·f). D is
//! continuous and increasing, so b(r), the largest v with D(v) ≤ r, is: m the largest integer
//! with m(m+1)/2 ≤ r/h, then f = (r/h − m(m+1)/2)/(m+1). (The continuous bound √(2ar) is
//! larger by about aΔt/2 and would let a joint at its bound overshoot its limit.)
//!
//! ## Why the box is never empty
//!
//! Let the previous command u ≥ 0 satisfy D(u) ≤ upper − q₀ and the joint move with it:
//! q₁ = q₀ + uΔt. Then the room at q₁ is at least D(u) − uΔt = D(max(u − aΔt, 0)), so the
//! brake point w = max(u − aΔt, 0) is viable at q₁; |w| ≤ |u| ≤ v_max; |w − u| ≤ aΔt; and on the
//! other side w ≥ 0 needs no room. So from every state the daemon produced (and a robot that
//! followed it) the brake point — the previous command moved towards 0 by at most aΔt — is in
//! the box (u < 0 by symmetry). The property test `the_box_is_never_empty_along_its_own_commands`
//! checks it over random limits, rates, states and commands.
//!
//! In floating point the bound is taken with a margin μ = 10⁻¹¹·(1 + |q| + |limit|) of room
//! kept back, and the state counts as viable against the bound without it: the rounding of
//! positions and rooms along a braking chain then never empties the box.
//!
//! A state the daemon did not produce (a robot pushed past its limit, a velocity limit lowered
//! below the command, a lagging drive) can make the intersection empty. Then the velocity limit
//! wins over the acceleration limit and both over viability: the box is the point of
//! velocity ∩ acceleration closest to the viable interval (the hardest allowed brake), and the
//! result says which limit gave way.

/// Largest velocity ≥ 0 from which a joint braking at `accel` per period of `dt` stops within
/// `room` (see the module docs); 0 for `room` ≤ 0.
pub fn braking_velocity(room: f64, accel: f64, dt: f64) -> f64 {
    if !(room > 0.0) {
        return 0.0;
    }
    if room == f64::INFINITY {
        return f64::INFINITY;
    }
    let step = accel * dt;
    let r = room / (step * dt);
    if !(r < 1e12) {
        // Over a million periods of braking (or a non-finite input): far beyond any velocity
        // limit; the continuous bound is as good (and m below would lose its integer steps).
        return (2.0 * accel * room).sqrt();
    }
    let tri = |m: f64| 0.5 * m * (m + 1.0);
    let mut m = (0.5 * ((1.0 + 8.0 * r).sqrt() - 1.0)).floor().max(0.0);
    // The square root may be off by one either way.
    for _ in 0..3 {
        if tri(m + 1.0) <= r {
            m += 1.0;
        }
        if m > 0.0 && tri(m) > r {
            m -= 1.0;
        }
    }
    let f = ((r - tri(m)) / (m + 1.0)).clamp(0.0, 1.0);
    (m + f) * step
}

/// The guaranteed acceleration of a rate `r · q̇` (`row` over the joint columns, one entry
/// per limit) within one period of every joint's acceleration box: ‖r‖² min_c a_c/|r_c| over
/// the columns with r_c ≠ 0 — what the step Δq̇ = α r with α = min_c a_cΔt/|r_c| gives, divided
/// by Δt. 0 for a zero row.
pub fn pair_acceleration(row: &[f64], limits: &[hik_config::resolved::JointLimits]) -> f64 {
    let (mut norm2, mut ratio) = (0.0f64, f64::INFINITY);
    for (r, l) in row.iter().zip(limits) {
        if *r != 0.0 {
            norm2 += r * r;
            ratio = ratio.min(l.acceleration / r.abs());
        }
    }
    if norm2 > 0.0 { norm2 * ratio } else { 0.0 }
}

/// How a joint's box was made.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum BoxStatus {
    /// All three limits hold.
    #[default]
    Ok,
    /// The position limit cannot be kept (the joint is past it, or too fast to stop before
    /// it): braking as hard as the acceleration limit allows.
    PositionGaveWay,
    /// The previous command is beyond the velocity limit by more than one period of
    /// acceleration: the velocity limit is met, the acceleration limit is not.
    AccelerationGaveWay,
}

/// One joint's box of velocities for the next period \[rad/s | m/s\].
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct JointBox {
    /// Lowest allowed velocity.
    pub lo: f64,
    /// Highest allowed velocity.
    pub hi: f64,
    /// The position limit (its braking bound) is what bounds one side: the row then shapes the
    /// damping of unmet levels (see [`crate::solver::Hqp::set_shapes_damping`]); a velocity or
    /// acceleration bound alone is a rate bound and does not.
    pub position_binds: bool,
    /// How it was made.
    pub status: BoxStatus,
}

/// The box of joint velocities for the next period from position `q` after the command
/// `prev`, within `lower..upper`, `vmax`, `accel` (module docs).
pub fn joint_box(
    q: f64,
    prev: f64,
    lower: f64,
    upper: f64,
    vmax: f64,
    accel: f64,
    dt: f64,
) -> JointBox {
    let step = accel * dt;
    let mut status = BoxStatus::Ok;
    let (mut lo, mut hi) = ((prev - step).max(-vmax), (prev + step).min(vmax));
    if lo > hi {
        // Beyond the velocity limit: the nearest velocity within it.
        let v = prev.clamp(-vmax, vmax);
        (lo, hi) = (v, v);
        status = BoxStatus::AccelerationGaveWay;
    }
    // The viable interval, with a margin μ of room kept back (strict) and without it
    // (generous). A command at the strict bound leaves its brake point viable at the next
    // state with μ to spare for the rounding of positions and rooms; the generous bound only
    // decides whether the state is viable at all, so that rounding never empties the box.
    let mu = 1e-11 * (1.0 + q.abs() + lower.abs().min(upper.abs()));
    let plo = -braking_velocity(q - lower - mu, accel, dt);
    let phi = braking_velocity(upper - q - mu, accel, dt);
    let position_binds = phi < hi || plo > lo;
    let plo_g = -braking_velocity(q - lower, accel, dt);
    let phi_g = braking_velocity(upper - q, accel, dt);
    if lo > phi_g || hi < plo_g {
        // Not viable: the hardest allowed brake towards the viable side.
        let v = if lo > phi_g { lo } else { hi };
        (lo, hi) = (v, v);
        if status == BoxStatus::Ok {
            status = BoxStatus::PositionGaveWay;
        }
    } else {
        let l = lo.max(plo).min(hi);
        (lo, hi) = (l, hi.min(phi).max(l));
    }
    JointBox { lo, hi, position_binds, status }
}

/// The command of a controlled stop: `prev` moved towards 0 by at most `accel · dt` (within
/// the box of every state the daemon produced, see the module docs).
pub fn brake(prev: f64, accel: f64, dt: f64) -> f64 {
    let step = accel * dt;
    if prev > step {
        prev - step
    } else if prev < -step {
        prev + step
    } else {
        0.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::solver::problems::SplitMix64;

    /// D(v) by its definition, summed.
    fn travel(v: f64, accel: f64, dt: f64) -> f64 {
        let mut s = 0.0;
        let mut w = v;
        while w > 0.0 {
            s += w * dt;
            w -= accel * dt;
        }
        s
    }

    #[test]
    fn the_braking_velocity_is_the_largest_that_stops_in_the_room() {
        let mut rng = SplitMix64::new(0x9E37_79B9_7F4A_7C15);
        let mut uniform = move || rng.uniform(0.0, 1.0);
        for _ in 0..20_000 {
            let dt = [1e-3, 2.5e-3, 1e-2, 2.5e-4][(uniform() * 4.0) as usize % 4];
            let accel = 0.5 + 50.0 * uniform();
            let room = 2.0 * uniform().powi(3);
            let v = braking_velocity(room, accel, dt);
            let d = travel(v, accel, dt);
            assert!(d <= room * (1.0 + 1e-12) + 1e-15, "D({v}) = {d} > {room}");
            // Any faster start overshoots.
            let faster = v + 1e-9 * accel.max(1.0);
            assert!(travel(faster, accel, dt) > room, "b({room}) = {v} is not the largest");
        }
        assert_eq!(braking_velocity(0.0, 10.0, 1e-3), 0.0);
        assert_eq!(braking_velocity(-1.0, 10.0, 1e-3), 0.0);
    }

    /// Along its own commands (any velocity in the box, the robot following it), the box is
    /// never empty, the position stays within the limits, and every step is within the
    /// velocity and acceleration limits.
    #[test]
    fn the_box_is_never_empty_along_its_own_commands() {
        let mut rng = SplitMix64::new(0x2545_F491_4F6C_DD1D);
        let mut uniform = move || rng.uniform(0.0, 1.0);
        let mut steps = 0usize;
        for _ in 0..2_000 {
            let dt = 1.0 / [100.0, 250.0, 500.0, 1000.0, 4000.0][(uniform() * 5.0) as usize % 5];
            let lower = -3.0 * uniform();
            let upper = lower + 1e-3 + 3.0 * uniform().powi(2);
            let vmax = 0.05 + 3.0 * uniform();
            let accel = 0.2 + 50.0 * uniform().powi(2);
            let mut q = lower + (upper - lower) * uniform();
            let mut prev = 0.0;
            for _ in 0..400 {
                let b = joint_box(q, prev, lower, upper, vmax, accel, dt);
                assert_eq!(
                    b.status,
                    BoxStatus::Ok,
                    "q {q} prev {prev} in [{lower}, {upper}] dt {dt} a {accel} vmax {vmax}"
                );
                assert!(b.lo <= b.hi);
                // Mostly the box's ends (the hardest commands), sometimes inside.
                let u = uniform();
                let v = if u < 0.4 {
                    b.hi
                } else if u < 0.8 {
                    b.lo
                } else {
                    b.lo + (b.hi - b.lo) * uniform()
                };
                assert!(v.abs() <= vmax * (1.0 + 1e-12));
                assert!((v - prev).abs() <= accel * dt * (1.0 + 1e-9));
                q += v * dt;
                let tol = 1e-12 * (1.0 + upper.abs().max(lower.abs()));
                assert!(q <= upper + tol && q >= lower - tol, "q {q} left [{lower}, {upper}]");
                prev = v;
                steps += 1;
            }
        }
        assert_eq!(steps, 2_000 * 400);
    }

    /// Braking from any command the box allowed stays in every later box and reaches zero
    /// in ⌈|v| / (aΔt)⌉ periods.
    #[test]
    fn a_controlled_stop_stays_in_the_box() {
        let (lower, upper, vmax, accel, dt) = (-1.0, 1.0, 2.0, 10.0, 1e-3);
        let mut q = 0.0;
        let mut prev = 0.0;
        // Run at the upper end of the box for a while: full speed towards the upper limit.
        for _ in 0..300 {
            let b = joint_box(q, prev, lower, upper, vmax, accel, dt);
            prev = b.hi;
            q += prev * dt;
        }
        assert!(prev > 1.0);
        let periods = (prev / (accel * dt)).ceil() as usize;
        for k in 0..periods + 1 {
            let b = joint_box(q, prev, lower, upper, vmax, accel, dt);
            let v = brake(prev, accel, dt);
            assert!(b.lo <= v && v <= b.hi, "step {k}: {v} outside [{}, {}]", b.lo, b.hi);
            q += v * dt;
            prev = v;
        }
        assert_eq!(prev, 0.0);
        assert!(q <= upper);
    }
}
