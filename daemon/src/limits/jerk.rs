//! # Jerk limits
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

use super::{BoxStatus, JointBox, brake, joint_box_lagged, steps_for};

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
pub(super) struct Steps {
    pub(super) vmax: f64,
    pub(super) a: f64,
    pub(super) j: f64,
}

impl Steps {
    /// The limits of a joint at period `dt` in the units of one period, the acceleration
    /// lowered by [`effective_step`]; `Err(a / dt)`, the acceleration to use without a jerk
    /// limit, where the jerk limit never binds (jΔt² ≥ 2aΔt: any step in [−aΔt, aΔt] is within
    /// one jerk step of any other, and P(x) = 0 for x ≤ aΔt).
    pub(super) fn new(vmax: f64, accel: f64, jerk: f64, dt: f64) -> Result<Self, f64> {
        let (j, a) = (jerk * dt * dt, effective_step(accel, jerk, dt));
        if j < 2.0 * a { Ok(Self { vmax, a, j }) } else { Err(a / dt) }
    }

    /// P(x) = Σ_{i≥1} max(x − i·j, 0): the velocity a change of x per period still adds when
    /// it is ramped down to zero at one jerk step per period.
    pub(super) fn p(&self, x: f64) -> f64 {
        let r = x / self.j;
        if !(r > 1.0) {
            return 0.0;
        }
        let m = r.floor();
        self.j * (0.5 * m * (m - 1.0) + m * (r - m))
    }

    /// E(v, s) = v + sgn(s)·P(|s|): the velocity at which a joint commanded `v` after a step
    /// `s` comes to rest in acceleration, ramping its step to zero as fast as it may.
    pub(super) fn rest(&self, v: f64, s: f64) -> f64 {
        if s >= 0.0 { v + self.p(s) } else { v - self.p(-s) }
    }

    /// The step σ after which a joint at `v` comes to rest in acceleration at velocity `y`:
    /// E(v + σ, σ) = y. E(v + σ, σ) = v + σ ± P(|σ|) is continuous and increasing in σ, and
    /// |σ| + P(|σ|) = j·(m(m+1)/2 + (m+1)·f) for |σ| = (m + f)·j: a triangular sum, inverted
    /// in closed form ([`steps_for`]).
    pub(super) fn step_to_rest_at(&self, v: f64, y: f64) -> f64 {
        let d = y - v;
        let x = self.j * steps_for(d.abs() / self.j, 0.0);
        if d >= 0.0 { x } else { -x }
    }

    /// The brake: the next step of the stop from (v, s), π(v, s). While the joint would come
    /// to rest in acceleration at a velocity E ≥ 0, it lowers its step by one jerk step per
    /// period down to −a, but never below the step σ₀ after which it comes to rest exactly at
    /// zero velocity (E(v + σ₀, σ₀) = 0); from σ₀ on it ramps its step up to zero and stops,
    /// velocity and acceleration together. (E < 0: mirrored.) See the module docs.
    pub(super) fn brake(&self, m: Motion) -> f64 {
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
    pub(super) fn travel(&self, m: Motion) -> (f64, f64) {
        let (lo, hi, _, _) = self.travel_and_speeds(m);
        (lo, hi)
    }

    /// The excursions of `travel` and the lowest and highest velocity along the trajectory.
    pub(super) fn travel_and_speeds(&self, m: Motion) -> (f64, f64, f64, f64) {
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
/// (+∞: none, then this is [`super::joint_box`]), from position `q` after the commands `m`: the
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
