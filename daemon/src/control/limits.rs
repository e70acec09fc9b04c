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
//!
//! ## Jerk limits
//!
//! Where a joint has a jerk limit j, the change of the command per period is itself limited:
//! with the last command v, its step s = v − v₋₁ and the next step σ (the next command
//! v + σ), |σ − s| ≤ J = jΔt² besides |σ| ≤ A = aΔt. Such a joint cannot brake at once: its
//! step must first be ramped down, and it must be ramped back to zero as the velocity reaches
//! zero (a last step of more than J into a held zero would break the jerk limit). Two
//! quantities, in the units of one period, say what it can still do:
//!
//! ```text
//! P(x) = Σ_{i≥1} max(x − iJ, 0)          the velocity a step x still adds while it is
//!                                         ramped down to zero at J per period
//! E(v, s) = v + sgn(s)·P(|s|)            the velocity at which (v, s) comes to rest in
//!                                         acceleration
//! ```
//!
//! With x = (m + f)·J (m an integer, f ∈ [0, 1)), x + P(x) = J·(m(m+1)/2 + (m+1)·f): the same
//! triangular sum as the braking bound, so E(v + σ, σ) — continuous and increasing in σ — is
//! inverted in closed form.
//!
//! **The brake** π(v, s), the next step of a controlled stop: while E(v, s) ≥ 0 (mirrored
//! below 0), σ = max(s − J, −A, σ₀) with σ₀ the step after which the joint comes to rest
//! exactly at zero velocity, E(v + σ₀, σ₀) = 0. It lowers the step by J per period to −A,
//! holds −A, and from σ₀ on ramps the step back up by J per period (E stays 0), reaching zero
//! velocity and zero step together. π is within the jerk and acceleration limits (the ramp
//! step s − J, or 0 from |s| ≤ J, keeps E, so σ₀ ≤ s + J), keeps E between 0 and its value
//! (so |E| ≤ v_max stays true and |v| ≤ |E| + P ≤ v_max), and is a feedback of the state
//! (v, s) alone.
//!
//! **The box**: the next step σ is in [s − J, s + J] ∩ [−A, A], keeps the velocity viable,
//! |E(v + σ, σ)| ≤ v_max (closed form), and keeps the position viable: the trajectory of π
//! from the next command (v + σ, σ) stays within the position limits. That trajectory is
//! summed in closed form where the step holds at −A and period by period on the ramps
//! (at most 3A/J + 2 periods; A is lowered to [`MAX_RAMP`]·J where it would be more: a
//! conservative acceleration limit, so that the cycle's work stays bounded). Its lowest and
//! highest positions grow with σ (property-tested), so the viable steps form an interval,
//! whose ends near a position limit are found by bisection, on the safe side.
//!
//! **Why it is never empty.** π is a feedback of the state, so the trajectory of π from the
//! state after one step of π is the tail of the trajectory from before: if (q, v, s) was
//! viable (the trajectory of π from it stays within the limits), the brake step π(v, s) is
//! in the next box. Every command the box allows is viable, so along the daemon's own
//! commands the box is never empty and the brake is always in it
//! (`the_jerk_box_is_never_empty_along_its_own_commands`, `a_jerk_limited_stop_stays_in_the_box`).
//! Where J ≥ 2A the jerk limit never binds and the box is the acceleration-only one.

/// Largest velocity ≥ 0 from which a joint braking at `accel` per period of `dt` stops within
/// `room` (see the module docs); 0 for `room` ≤ 0.
pub fn braking_velocity(room: f64, accel: f64, dt: f64) -> f64 {
    braking_velocity_after(room, accel, dt, 0.0)
}

/// [`braking_velocity`] when the braking starts only after `wait` whole periods at the
/// starting velocity (a jerk-limited drive's acceleration ramp, see [`ramp_periods`]): the
/// largest v with `wait·vΔt + D(v) ≤ room`. With v = (m + f)·aΔt that travel is
/// h·(m(m+1)/2 + wait·m + (m + 1 + wait)·f), h = aΔt², continuous and increasing in v.
pub fn braking_velocity_after(room: f64, accel: f64, dt: f64, wait: f64) -> f64 {
    if !(room > 0.0) {
        return 0.0;
    }
    if room == f64::INFINITY {
        return f64::INFINITY;
    }
    let step = accel * dt;
    steps_for(room / (step * dt), wait) * step
}

/// The x = m + f (m an integer ≥ 0, f ∈ [0, 1)) with m(m+1)/2 + n·m + (m + 1 + n)·f = `y`,
/// for y ≥ 0 and n ≥ 0: the inverse of a triangular sum of steps (see the module docs).
fn steps_for(y: f64, n: f64) -> f64 {
    if !(y > 0.0) {
        return 0.0;
    }
    if !(y < 1e12) {
        // Over a million steps (or a non-finite input): the continuous inverse is as good
        // (and m below would lose its integer steps).
        return (2.0 * y + (n + 0.5) * (n + 0.5)).sqrt() - (n + 0.5);
    }
    let g = |m: f64| 0.5 * m * (m + 1.0) + n * m;
    let b = n + 0.5;
    let mut m = ((b * b + 2.0 * y).sqrt() - b).floor().max(0.0);
    // The square root may be off by one either way.
    for _ in 0..3 {
        if g(m + 1.0) <= y {
            m += 1.0;
        }
        if m > 0.0 && g(m) > y {
            m -= 1.0;
        }
    }
    m + ((y - g(m)) / (m + 1.0 + n)).clamp(0.0, 1.0)
}

/// Whole periods a jerk-limited joint needs to swing its acceleration from +`accel` to
/// −`accel` (`2a / (jΔt)`, rounded up; 0 without a jerk limit): how long a pair's braking can
/// wait on its joints' acceleration ramps.
pub fn ramp_periods(accel: f64, jerk: f64, dt: f64) -> f64 {
    if jerk.is_finite() && jerk > 0.0 && dt > 0.0 {
        (2.0 * accel / (jerk * dt) - 1e-9).ceil().max(0.0)
    } else {
        0.0
    }
}

/// The guaranteed acceleration of a rate `r · q̇` (`row` over the joint columns, one entry
/// per limit) within one period of every joint's acceleration box: ‖r‖² min_c a_c/|r_c| over
/// the columns with r_c ≠ 0 — what the step Δq̇ = α r with α = min_c a_cΔt/|r_c| gives, divided
/// by Δt — and the whole periods the rate may wait before it brakes so, the longest
/// acceleration ramp of those joints ([`ramp_periods`]; 0 without jerk limits). a_c is the
/// acceleration the box uses at the period `dt` ([`effective_step`]). (0, 0) for a zero row.
pub fn pair_acceleration(
    row: &[f64],
    limits: &[hik_config::resolved::JointLimits],
    dt: f64,
) -> (f64, f64) {
    let (mut norm2, mut ratio, mut wait) = (0.0f64, f64::INFINITY, 0.0f64);
    for (r, l) in row.iter().zip(limits) {
        if *r != 0.0 {
            norm2 += r * r;
            let a = if l.jerk.is_finite() {
                effective_step(l.acceleration, l.jerk, dt) / dt
            } else {
                l.acceleration
            };
            ratio = ratio.min(a / r.abs());
            wait = wait.max(ramp_periods(a, l.jerk, dt));
        }
    }
    if norm2 > 0.0 { (norm2 * ratio, wait) } else { (0.0, 0.0) }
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
    joint_box_lagged(q, prev, lower, upper, vmax, accel, dt, 0.0)
}

/// [`joint_box`] for a drive that trails its commands: after a command changes, the joint
/// still travels `wait` periods at its velocity before braking takes hold (a first-order
/// velocity loop of time constant τ trails by τ·q̇: `wait` = τ/Δt). The braking bound is then
/// [`braking_velocity_after`] `wait` periods, which keeps the never-empty argument of the
/// module docs: from a viable u, room − uΔt ≥ wait·Δt·(u − aΔt) + D(u − aΔt).
#[allow(clippy::too_many_arguments)]
pub fn joint_box_lagged(
    q: f64,
    prev: f64,
    lower: f64,
    upper: f64,
    vmax: f64,
    accel: f64,
    dt: f64,
    wait: f64,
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
    let plo = -braking_velocity_after(q - lower - mu, accel, dt, wait);
    let phi = braking_velocity_after(upper - q - mu, accel, dt, wait);
    let position_binds = phi < hi || plo > lo;
    let plo_g = -braking_velocity_after(q - lower, accel, dt, wait);
    let phi_g = braking_velocity_after(upper - q, accel, dt, wait);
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

/// Acceleration steps a jerk-limited joint may take to reach its acceleration limit, at
/// most: above it, the acceleration used is lowered to `MAX_RAMP` jerk steps per period
/// ([`effective_step`]), which bounds the work of summing the brake's trajectory per joint and step.
pub const MAX_RAMP: f64 = 64.0;

/// The largest velocity change per period \[rad/s | m/s\] the box allows, `aΔt`, lowered to
/// `MAX_RAMP · jΔt²` where the jerk limit would need more periods to reach it.
pub fn effective_step(accel: f64, jerk: f64, dt: f64) -> f64 {
    (accel * dt).min(MAX_RAMP * jerk * dt * dt)
}

/// The command sequence's memory of one joint for the jerk limit: the last command `v` and
/// its change from the one before, `step` = v − v₋₁ \[rad/s | m/s\]. A robot at rest: zeros.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Motion {
    /// The last command.
    pub v: f64,
    /// The last command minus the one before.
    pub step: f64,
}

/// One joint's limits in the units of one period: `vmax` \[rad/s\], `a` = aΔt and `j` = jΔt²
/// (velocity change, and change of the velocity change, per period), room in \[rad\].
#[derive(Debug, Clone, Copy, PartialEq)]
struct Steps {
    vmax: f64,
    a: f64,
    j: f64,
}

impl Steps {
    /// The limits of a joint at period `dt` in the units of one period, the acceleration
    /// lowered by [`effective_step`]; `Err(a / dt)`, the acceleration to use without a jerk
    /// limit, where the jerk limit never binds (jΔt² ≥ 2aΔt: any step in [−aΔt, aΔt] is within
    /// one jerk step of any other, and P(x) = 0 for x ≤ aΔt).
    fn new(vmax: f64, accel: f64, jerk: f64, dt: f64) -> Result<Self, f64> {
        let (j, a) = (jerk * dt * dt, effective_step(accel, jerk, dt));
        if j < 2.0 * a { Ok(Self { vmax, a, j }) } else { Err(a / dt) }
    }

    /// P(x) = Σ_{i≥1} max(x − i·j, 0): the velocity a change of x per period still adds when
    /// it is ramped down to zero at one jerk step per period.
    fn p(&self, x: f64) -> f64 {
        let r = x / self.j;
        if !(r > 1.0) {
            return 0.0;
        }
        let m = r.floor();
        self.j * (0.5 * m * (m - 1.0) + m * (r - m))
    }

    /// E(v, s) = v + sgn(s)·P(|s|): the velocity at which a joint commanded `v` after a step
    /// `s` comes to rest in acceleration, ramping its step to zero as fast as it may.
    fn rest(&self, v: f64, s: f64) -> f64 {
        if s >= 0.0 { v + self.p(s) } else { v - self.p(-s) }
    }

    /// The step σ after which a joint at `v` comes to rest in acceleration at velocity `y`:
    /// E(v + σ, σ) = y. E(v + σ, σ) = v + σ ± P(|σ|) is continuous and increasing in σ, and
    /// |σ| + P(|σ|) = j·(m(m+1)/2 + (m+1)·f) for |σ| = (m + f)·j: a triangular sum, inverted
    /// in closed form ([`steps_for`]).
    fn step_to_rest_at(&self, v: f64, y: f64) -> f64 {
        let d = y - v;
        let x = self.j * steps_for(d.abs() / self.j, 0.0);
        if d >= 0.0 { x } else { -x }
    }

    /// The brake: the next step of the stop from (v, s), π(v, s). While the joint would come
    /// to rest in acceleration at a velocity E ≥ 0, it lowers its step by one jerk step per
    /// period down to −a, but never below the step σ₀ after which it comes to rest exactly at
    /// zero velocity (E(v + σ₀, σ₀) = 0); from σ₀ on it ramps its step up to zero and stops,
    /// velocity and acceleration together. (E < 0: mirrored.) See the module docs.
    fn brake(&self, m: Motion) -> f64 {
        let root = self.step_to_rest_at(m.v, 0.0);
        let (lo, hi) = ((m.step - self.j).max(-self.a), (m.step + self.j).min(self.a));
        let s = if self.rest(m.v, m.step) >= 0.0 { lo.max(root) } else { hi.min(root) };
        s.clamp(lo.min(hi), hi.max(lo))
    }

    /// The lowest and the highest partial sum Σ_{i≤k} v_i, k ≥ −1 (0 included), of the
    /// velocities of the brake's trajectory from `m` (v₀ = m.v, then the brake's commands to
    /// rest) \[rad/s · periods\]: the joint's excursion below and above its position, over Δt.
    /// Non-finite input: (−∞, +∞).
    #[cfg(test)]
    fn travel(&self, m: Motion) -> (f64, f64) {
        let (lo, hi, _, _) = self.travel_and_speeds(m);
        (lo, hi)
    }

    /// The excursions of `travel` and the lowest and highest velocity along the trajectory.
    fn travel_and_speeds(&self, m: Motion) -> (f64, f64, f64, f64) {
        if !(m.v.is_finite() && m.step.is_finite()) {
            let inf = f64::INFINITY;
            return (-inf, inf, -inf, inf);
        }
        if self.rest(m.v, m.step) < 0.0 {
            let (lo, hi, vlo, vhi) = self.travel_and_speeds(Motion { v: -m.v, step: -m.step });
            return (-hi, -lo, -vhi, -vlo);
        }
        let (mut v, mut s) = (m.v, m.step);
        let mut sum = v;
        let (mut lo, mut hi) = (sum.min(0.0), sum.max(0.0));
        // The velocity rises only while the step is positive, on the first ramp; it is lowest
        // at the start or at rest.
        let (vlo, mut vhi) = (v.min(0.0), v.max(0.0));
        // Lowering the step towards −a (at most 2a/j + 1 periods, see `MAX_RAMP`): until the
        // step σ₀ that lands at zero is above the next one.
        let mut guard = 0;
        loop {
            let c = (s - self.j).max(-self.a);
            // σ₀ > c: E(v + c, c) < 0.
            if self.rest(v + c, c) < 0.0 {
                break;
            }
            if c <= -self.a {
                // Holding −a while v ≥ a + P(a) = Q(a), the velocity at which −a still lands
                // on or above zero: n periods of v − a, v − 2a, …, v − n·a.
                let q = self.a + self.p(self.a);
                let n = ((v - q) / self.a).floor() + 1.0;
                if n > 0.0 {
                    sum += n * v - self.a * 0.5 * n * (n + 1.0);
                    v -= n * self.a;
                    s = -self.a;
                    (lo, hi) = (lo.min(sum), hi.max(sum));
                }
                break;
            }
            s = c;
            v += s;
            vhi = vhi.max(v);
            sum += v;
            (lo, hi) = (lo.min(sum), hi.max(sum));
            guard += 1;
            if guard > 4 * MAX_RAMP as usize + 8 {
                break;
            }
        }
        // Landing: the step σ₀, then one jerk step more per period up to zero.
        s = self.step_to_rest_at(v, 0.0).max((s - self.j).max(-self.a));
        loop {
            v += s;
            sum += v;
            (lo, hi) = (lo.min(sum), hi.max(sum));
            if s >= 0.0 {
                break;
            }
            s = (s + self.j).min(0.0);
            guard += 1;
            if guard > 8 * MAX_RAMP as usize + 16 {
                break;
            }
        }
        (lo, hi, vlo, vhi)
    }
}

/// One joint's box of velocities for the next period with a jerk limit `jerk` \[rad/s³ | m/s³\]
/// (+∞: none, then this is [`joint_box`]), from position `q` after the commands `m`: the
/// module docs' box, further intersected with the jerk box
/// [v + s − jΔt², v + s + jΔt²] (the velocity change per period moves by at most jΔt²), the
/// velocity viability |E| ≤ v_max (the joint can still ramp its acceleration to zero within
/// its velocity limit) and the position viability of the jerk-limited brake (module docs).
///
/// `wait` periods of a trailing drive (see [`joint_box_lagged`]) add `wait` periods at the
/// trajectory's fastest velocity towards each limit to its excursion there: the fastest
/// velocity of a tail is at most the whole trajectory's, so the argument of the module docs
/// still holds.
#[allow(clippy::too_many_arguments)]
pub fn joint_box_jerk(
    q: f64,
    m: Motion,
    lower: f64,
    upper: f64,
    vmax: f64,
    accel: f64,
    jerk: f64,
    dt: f64,
    wait: f64,
) -> JointBox {
    let k = match Steps::new(vmax, accel, jerk, dt) {
        Ok(k) => k,
        Err(accel) => return joint_box_lagged(q, m.v, lower, upper, vmax, accel, dt, wait),
    };
    let (a, j) = (k.a, k.j);
    let wait = if wait.is_finite() { wait.max(0.0) } else { 0.0 };
    let v = m.v;
    let mut status = BoxStatus::Ok;
    let (mut slo, mut shi) = ((m.step - j).max(-a), (m.step + j).min(a));
    if slo > shi {
        // A step beyond the acceleration limit (not one of the daemon's): the jerk gives way.
        (slo, shi) = (-a, a);
        status = BoxStatus::AccelerationGaveWay;
    }
    // Velocity viability with a margin (strict, 10⁻¹² of v_max kept back) and without it
    // (generous), for the same reason as the position's margin below: a ramp that keeps E at
    // the strict bound stays within the generous one through the rounding of E.
    let vlo = k.step_to_rest_at(v, -vmax).max(-vmax - v);
    let vhi = k.step_to_rest_at(v, vmax).min(vmax - v);
    let (glo, ghi) = (slo.max(vlo), shi.min(vhi));
    let vs = vmax * (1.0 - 1e-12);
    let (tlo, thi) = (slo.max(k.step_to_rest_at(v, -vs)), shi.min(k.step_to_rest_at(v, vs)));
    let mut lo = tlo.clamp(glo.min(ghi), ghi);
    let mut hi = thi.clamp(lo, ghi.max(lo));
    if glo > ghi {
        // Too fast to keep the velocity limit within the jerk and acceleration limits: the
        // step nearest the velocity-viable one, then the velocity limit itself.
        let s = if slo > vhi { slo } else { shi };
        let s = s.clamp(-vmax - v, vmax - v);
        return JointBox {
            lo: v + s,
            hi: v + s,
            position_binds: false,
            status: BoxStatus::AccelerationGaveWay,
        };
    }
    // Position: the brake's excursion from the next command on, against the room with a
    // margin μ kept back (strict) and without it (generous), as in `joint_box`.
    let mu = 1e-11 * (1.0 + q.abs() + lower.abs().min(upper.abs()));
    let exc = |s: f64| {
        let (l, h, vl, vh) = k.travel_and_speeds(Motion { v: v + s, step: s });
        (l + wait * vl, h + wait * vh)
    };
    let fits = |s: f64, margin: f64| {
        let (l, h) = exc(s);
        (q + l * dt >= lower + margin, q + h * dt <= upper - margin)
    };
    let b = k.brake(m).clamp(lo, hi);
    let (ok_lo, ok_hi) = fits(b, 0.0);
    if !(ok_lo && ok_hi) {
        let s = if ok_lo { lo } else { hi };
        return JointBox {
            lo: v + s,
            hi: v + s,
            position_binds: true,
            status: if status == BoxStatus::Ok { BoxStatus::PositionGaveWay } else { status },
        };
    }
    let (lo0, hi0) = (lo, hi);
    // Both excursions grow with the step (property-tested): bisect for the ends that fit.
    if !fits(hi, mu).1 {
        hi = bisect(b, hi, |s| fits(s, mu).1);
    }
    if !fits(lo, mu).0 {
        lo = bisect(b, lo, |s| fits(s, mu).0);
    }
    JointBox { lo: v + lo, hi: v + hi, position_binds: lo > lo0 || hi < hi0, status }
}

/// Bisections of a jerk-limited box's end near a position limit: its end within 2⁻³⁰ of the
/// step range of the exact one (on the safe side).
const BISECTIONS: usize = 30;

/// The last point found to satisfy `ok` bisecting from `good` (which does) towards `bad`
/// (which does not), [`BISECTIONS`] times.
fn bisect(mut good: f64, mut bad: f64, ok: impl Fn(f64) -> bool) -> f64 {
    for _ in 0..BISECTIONS {
        let mid = 0.5 * (good + bad);
        if ok(mid) { good = mid } else { bad = mid }
    }
    good
}

/// The command of a controlled stop with a jerk limit (+∞: [`brake`]): the next command of
/// the brake from `m` (module docs), within every later box of a state the daemon produced.
pub fn brake_jerk(m: Motion, accel: f64, jerk: f64, dt: f64) -> f64 {
    match Steps::new(f64::INFINITY, accel, jerk, dt) {
        Ok(k) => m.v + k.brake(m),
        Err(accel) => brake(m.v, accel, dt),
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
            // Waiting w periods first: w·vΔt + D(v), the same way.
            let w = if uniform() < 0.5 { (10.0 * uniform()).floor() } else { 10.0 * uniform() };
            let v = braking_velocity_after(room, accel, dt, w);
            let d = w * v * dt + travel(v, accel, dt);
            assert!(d <= room * (1.0 + 1e-12) + 1e-15, "wait {w}: {d} > {room}");
            let faster = v + 1e-9 * accel.max(1.0);
            let d = w * faster * dt + travel(faster, accel, dt);
            assert!(d > room, "wait {w}: b({room}) = {v} is not the largest");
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
            let wait = if uniform() < 0.5 { 0.0 } else { 10.0 * uniform() };
            let mut q = lower + (upper - lower) * uniform();
            let mut prev = 0.0;
            for _ in 0..400 {
                let b = joint_box_lagged(q, prev, lower, upper, vmax, accel, dt, wait);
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

    /// A random jerk-limited joint: (dt, lower, upper, vmax, accel, jerk), jerk binding.
    fn jerk_joint(uniform: &mut impl FnMut() -> f64) -> (f64, f64, f64, f64, f64, f64) {
        let dt = 1.0 / [100.0, 250.0, 500.0, 1000.0, 4000.0][(uniform() * 5.0) as usize % 5];
        let lower = -3.0 * uniform();
        let upper = lower + 1e-3 + 3.0 * uniform().powi(2);
        let vmax = 0.05 + 3.0 * uniform();
        let accel = 0.2 + 50.0 * uniform().powi(2);
        // From one to ~80 periods to reach the acceleration limit (beyond MAX_RAMP: lowered).
        let jerk = accel / (dt * (1.0 + 80.0 * uniform().powi(2)));
        (dt, lower, upper, vmax, accel, jerk)
    }

    /// The brake's trajectory run command by command: every command within the velocity,
    /// acceleration and jerk limits from a velocity-viable start, at rest (velocity and step)
    /// at the end; its excursions are what `travel` computes in closed form.
    #[test]
    fn the_jerk_limited_brake_stops_within_the_limits_and_travel_sums_it() {
        let mut rng = SplitMix64::new(0x1234_5678_9ABC_DEF1);
        let mut uniform = move || rng.uniform(0.0, 1.0);
        for case in 0..5_000 {
            let (dt, _, _, vmax, accel, jerk) = jerk_joint(&mut uniform);
            let a = effective_step(accel, jerk, dt);
            let k = Steps { vmax, a, j: jerk * dt * dt };
            // A velocity-viable start: |E| ≤ vmax.
            let (mut v, mut s);
            loop {
                s = a * (2.0 * uniform() - 1.0);
                v = vmax * (2.0 * uniform() - 1.0);
                if k.rest(v, s).abs() <= vmax && (v - s).abs() <= vmax {
                    break;
                }
            }
            let (lo, hi) = k.travel(Motion { v, step: s });
            let (mut sum, mut slo, mut shi) = (v, v.min(0.0), v.max(0.0));
            let mut n = 0;
            while !(v == 0.0 && s == 0.0) {
                let m = Motion { v, step: s };
                let s2 = k.brake(m);
                assert!(s2.abs() <= a * (1.0 + 1e-12), "case {case}: step {s2} > {a}");
                assert!((s2 - s).abs() <= k.j * (1.0 + 1e-9), "case {case}: jerk step");
                v += s2;
                assert!(v.abs() <= vmax * (1.0 + 1e-9), "case {case}: v {v} > {vmax}");
                s = s2;
                sum += v;
                (slo, shi) = (slo.min(sum), shi.max(sum));
                // Rounding leaves a residue of ulps: snap it.
                if v.abs() < 1e-12 * vmax && s.abs() <= k.j {
                    v = 0.0;
                    s = if s.abs() < 1e-12 * a { 0.0 } else { s };
                }
                n += 1;
                assert!(n < 100_000, "case {case}: the brake does not stop");
            }
            let tol = 1e-9 * (1.0 + shi.abs() + slo.abs());
            assert!(
                (lo - slo).abs() <= tol && (hi - shi).abs() <= tol,
                "case {case}: travel ({lo}, {hi}) vs summed ({slo}, {shi})"
            );
        }
    }

    /// The excursions of the brake grow with the next step: the set of steps whose brake fits
    /// the room is an interval, so the box's ends found by bisection bound it.
    #[test]
    fn the_brakes_excursions_grow_with_the_step() {
        let mut rng = SplitMix64::new(0xDEAD_BEEF_CAFE_F00D);
        let mut uniform = move || rng.uniform(0.0, 1.0);
        for case in 0..3_000 {
            let (dt, _, _, vmax, accel, jerk) = jerk_joint(&mut uniform);
            let a = effective_step(accel, jerk, dt);
            let k = Steps { vmax, a, j: jerk * dt * dt };
            let v = vmax * (2.0 * uniform() - 1.0);
            let s0 = a * (2.0 * uniform() - 1.0);
            let (slo, shi) = ((s0 - k.j).max(-a), (s0 + k.j).min(a));
            let (mut plo, mut phi) = (f64::NEG_INFINITY, f64::NEG_INFINITY);
            for i in 0..=200 {
                let s = slo + (shi - slo) * f64::from(i) / 200.0;
                let (l, h) = k.travel(Motion { v: v + s, step: s });
                let tol = 1e-9 * (1.0 + l.abs() + h.abs());
                assert!(l >= plo - tol && h >= phi - tol, "case {case}: not monotone at {s}");
                (plo, phi) = (l, h);
            }
        }
    }

    /// Along its own commands, with jerk limits, the box is never empty, the position stays
    /// within its limits, and every command is within the velocity, acceleration and jerk
    /// limits.
    #[test]
    fn the_jerk_box_is_never_empty_along_its_own_commands() {
        let mut rng = SplitMix64::new(0x0BAD_5EED_0F1C_E0FF);
        let mut uniform = move || rng.uniform(0.0, 1.0);
        let mut bound = 0usize;
        for case in 0..2_000 {
            let (dt, lower, upper, vmax, accel, jerk) = jerk_joint(&mut uniform);
            // Half the joints on a trailing drive (up to 10 periods).
            let wait = if uniform() < 0.5 { 0.0 } else { 10.0 * uniform() };
            let mut q = lower + (upper - lower) * uniform();
            let mut m = Motion::default();
            for k in 0..400 {
                let b = joint_box_jerk(q, m, lower, upper, vmax, accel, jerk, dt, wait);
                assert_eq!(
                    b.status,
                    BoxStatus::Ok,
                    "case {case} step {k}: q {q} {m:?} in [{lower}, {upper}] dt {dt} a {accel} \
                     j {jerk} vmax {vmax}"
                );
                assert!(b.lo <= b.hi);
                bound += usize::from(b.position_binds);
                let u = uniform();
                let v = if u < 0.4 {
                    b.hi
                } else if u < 0.8 {
                    b.lo
                } else {
                    b.lo + (b.hi - b.lo) * uniform()
                };
                let s = v - m.v;
                assert!(v.abs() <= vmax * (1.0 + 1e-12), "case {case}: |v| {v} > {vmax}");
                assert!(s.abs() <= accel * dt * (1.0 + 1e-9), "case {case}: acceleration");
                assert!(
                    (s - m.step).abs() <= jerk * dt * dt * (1.0 + 1e-9) + 1e-15,
                    "case {case} step {k}: jerk {} > {}",
                    (s - m.step).abs(),
                    jerk * dt * dt
                );
                q += v * dt;
                let tol = 1e-12 * (1.0 + upper.abs().max(lower.abs()));
                assert!(
                    q <= upper + tol && q >= lower - tol,
                    "case {case}: q {q} left [{lower}, {upper}]"
                );
                m = Motion { v, step: s };
            }
        }
        // The position limits were reached often enough to mean something.
        assert!(bound > 2_000 * 400 / 50, "position bound only {bound} times");
    }

    /// A controlled stop with a jerk limit from any state the box allowed stays in every later
    /// box and comes to rest.
    #[test]
    fn a_jerk_limited_stop_stays_in_the_box() {
        let mut rng = SplitMix64::new(0x5151_5151_1234_4321);
        let mut uniform = move || rng.uniform(0.0, 1.0);
        for case in 0..500 {
            let (dt, lower, upper, vmax, accel, jerk) = jerk_joint(&mut uniform);
            // Half the joints on a trailing drive (up to 10 periods).
            let wait = if uniform() < 0.5 { 0.0 } else { 10.0 * uniform() };
            let mut q = lower + (upper - lower) * uniform();
            let mut m = Motion::default();
            let run = (uniform() * 300.0) as usize;
            for _ in 0..run {
                let b = joint_box_jerk(q, m, lower, upper, vmax, accel, jerk, dt, wait);
                let v = if uniform() < 0.5 { b.hi } else { b.lo };
                q += v * dt;
                m = Motion { v, step: v - m.v };
            }
            let mut n = 0;
            while m.v != 0.0 || m.step != 0.0 {
                let b = joint_box_jerk(q, m, lower, upper, vmax, accel, jerk, dt, wait);
                let v = brake_jerk(m, accel, jerk, dt);
                assert!(
                    b.lo <= v && v <= b.hi,
                    "case {case}: stop {v} outside [{}, {}]",
                    b.lo,
                    b.hi
                );
                q += v * dt;
                m = Motion { v, step: v - m.v };
                n += 1;
                assert!(n < 100_000, "case {case}: no stop");
            }
            assert!(q <= upper + 1e-12 && q >= lower - 1e-12);
        }
    }
}
