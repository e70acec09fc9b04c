//! What a drive can follow: the hard limits of level 0, the joint velocities a drive can
//! follow from where it is, and the discrete-time braking bounds the collision dampers use.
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
//! ## A measured velocity
//!
//! The box stays around the previous command also when the driver reports the joint's
//! measured velocity m (`STATE_VELOCITY_MEASURED`): the commands are then a stream within the
//! acceleration limits whatever the measurement says, which is what a drive's interface checks
//! (libfranka's rate limits are on the commanded signal). The measurement bounds how far the
//! command may lead the robot instead ([`within_lead`]). A drive with a first-order velocity
//! loop of time constant τ (`control.drive-time-constant-s`) behind a transport delay d
//! (`control.drive-delay-periods` · Δt) has a velocity that is a weighted mean of its past
//! commands, the weights' mean age d + τ; the commands change by at most aΔt per period, so the
//! newest command leads that mean by at most a·(d + τ), and by a·(Δt + d + τ) counting its own
//! step. A multibody robot's light joints trail further than a first-order model: in the
//! physics check (README) the wrist of the MuJoCo model of builtin:reem-like lags its command
//! by up to 4.6 times that bound for about 50 ms after a task push (its 0.006 kg m² pushed by
//! the arm's own accelerations), and a band that tight changes the path the arm takes. The band
//! is there to keep a command from running away from a drive that does not follow (blocked,
//! stopped by its own protection, saturated), not to shave the accelerations of one that does:
//! its half-width is [`measured_lead`], L = `LEAD_MARGIN` · a·(Δt + d + τ), and the command is
//! kept within
//!
//! ```text
//! [min(m − L, 0), max(m + L, 0)]
//! ```
//!
//! of the measurement — never kept from rest: a command may always brake towards zero however
//! far the robot is behind it (a robot faster than its command is what breaks a safety
//! distance; a band that held the command near the measurement would brake it more slowly).
//! Where the band misses the box (a drive blocked, saturated or slower than its model), the
//! command is the box's edge nearest to it: it moves towards the measurement as fast as its own
//! acceleration limit allows. The band is cut out of the box, never widens it: every command
//! stays a point of the box, so the never-empty arguments above (and their property tests,
//! which take any point of the box) hold unchanged. (Centring the box on m instead, as before,
//! broke both: a drive lagging by τ then accelerates and brakes at about a·Δt/τ, which the
//! dampers' braking bound does not count on — −11 mm past d_s in the physics check — and a
//! measurement that jumps makes the command jump.)
//!
//! The jerk-limited box and brake: [`joint_box_jerk`], [`brake_jerk`].

mod jerk;
#[cfg(test)]
mod tests;

pub use jerk::{MAX_RAMP, Motion, brake_jerk, effective_step, joint_box_jerk};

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

/// Whether a joint at velocity `v` ≥ 0 stops within `room` with a margin, so that
/// [`braking_velocity_after`]`(room, accel, dt, wait)` ≥ v without computing it: with
/// x = v/(aΔt) = m + f, the travel h·(m(m+1)/2 + wait·m + (m + 1 + wait)·f) is at most
/// h·((x + 1)²/2 + wait·(x + 1)) (since m(m+1)/2 + (m+1)f ≤ (x+1)²/2 and wait·x ≤ wait·(x + 1)),
/// and that bound exceeds the travel by at least h/2, far beyond the rounding of the exact
/// inverse. False for any non-finite or NaN input (the caller then computes the bound).
fn room_suffices(room: f64, v: f64, accel: f64, dt: f64, wait: f64) -> bool {
    let step = accel * dt;
    let x1 = v / step + 1.0;
    let bound = step * dt * (0.5 * x1 * x1 + wait * x1);
    bound.is_finite() && bound <= room
}

/// The x = m + f (m an integer ≥ 0, f ∈ [0, 1)) with m(m+1)/2 + n·m + (m + 1 + n)·f = `y`,
/// for y ≥ 0 and n ≥ 0: the inverse of a triangular sum of steps (see the module docs).
pub(super) fn steps_for(y: f64, n: f64) -> f64 {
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

/// One joint column's part in a pair's braking: the acceleration its box uses at the period
/// `dt` ([`effective_step`]) and its acceleration ramp in whole periods ([`ramp_periods`]).
fn column_braking(l: &hik_config::resolved::JointLimits, dt: f64) -> (f64, f64) {
    let a = if l.jerk.is_finite() {
        effective_step(l.acceleration, l.jerk, dt) / dt
    } else {
        l.acceleration
    };
    (a, ramp_periods(a, l.jerk, dt))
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
            let (a, w) = column_braking(l, dt);
            ratio = ratio.min(a / r.abs());
            wait = wait.max(w);
        }
    }
    if norm2 > 0.0 { (norm2 * ratio, wait) } else { (0.0, 0.0) }
}

/// Whether the rate `row · q̇` of [`pair_acceleration`], approaching at `v` ≥ 0, surely stops
/// within `room`: `braking_velocity_after(room, a_pair, dt, wait) ≥ v` for the pair's
/// (a_pair, wait), checked without a division per column from the lower bound
/// a_pair = ‖r‖² min_c a_c/|r_c| ≥ ‖r‖² (min_c a_c)/max_c |r_c| (the travel only grows as the
/// deceleration falls) and the travel bound of `room_suffices`. False where it cannot tell
/// (a zero row, non-finite input): the caller then computes the bound.
pub fn pair_stops_within(
    row: &[f64],
    limits: &[hik_config::resolved::JointLimits],
    dt: f64,
    room: f64,
    v: f64,
) -> bool {
    let (mut norm2, mut rmax, mut amin, mut wait) = (0.0f64, 0.0f64, f64::INFINITY, 0.0f64);
    for (r, l) in row.iter().zip(limits) {
        if *r != 0.0 {
            norm2 += r * r;
            rmax = rmax.max(r.abs());
            let (a, w) = column_braking(l, dt);
            amin = amin.min(a);
            wait = wait.max(w);
        }
    }
    let a_lb = norm2 * amin / rmax;
    a_lb > 0.0 && a_lb.is_finite() && room_suffices(room, v, a_lb, dt, wait)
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
    // A side whose velocity bound points away from its limit (or stops well within its room,
    // `room_suffices`) cannot be cut by it: its braking bounds are not computed (+∞, which
    // gives the box the exact bounds would).
    let (rlo, rhi) = (q - lower - mu, upper - q - mu);
    let need_lo = !(lo >= 0.0) && !room_suffices(rlo, -lo, accel, dt, wait);
    let need_hi = !(hi <= 0.0) && !room_suffices(rhi, hi, accel, dt, wait);
    let inf = f64::INFINITY;
    let plo = if need_lo { -braking_velocity_after(rlo, accel, dt, wait) } else { -inf };
    let phi = if need_hi { braking_velocity_after(rhi, accel, dt, wait) } else { inf };
    let position_binds = phi < hi || plo > lo;
    let plo_g = if need_lo { -braking_velocity_after(q - lower, accel, dt, wait) } else { -inf };
    let phi_g = if need_hi { braking_velocity_after(upper - q, accel, dt, wait) } else { inf };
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

/// How many first-order lags a·(Δt + d + τ) a command may lead a measured velocity (module
/// docs: a multibody robot's light joints trail by up to about four).
pub const LEAD_MARGIN: f64 = 4.0;

/// The half-width L \[rad/s | m/s\] of the band a measured velocity puts around the next
/// command: `LEAD_MARGIN` · `accel` · (`dt` + `delay` + `tau`), with the period `dt`, the
/// drives' transport delay `delay` and time constant `tau` \[s\] (module docs).
pub fn measured_lead(accel: f64, dt: f64, delay: f64, tau: f64) -> f64 {
    LEAD_MARGIN * accel * (dt + delay.max(0.0) + tau.max(0.0))
}

/// The part of the box `b` whose commands lead the measured velocity `measured` by at most
/// `lead` \[rad/s | m/s\] except towards rest (`[min(m − lead, 0), max(m + lead, 0)]`, see the
/// module docs), or the edge of `b` nearest to that band where they do not meet: always a
/// non-empty part of `b`. A non-finite or negative `lead` leaves `b` as it is.
pub fn within_lead(b: JointBox, measured: f64, lead: f64) -> JointBox {
    if !((0.0..f64::INFINITY).contains(&lead) && measured.is_finite() && b.lo <= b.hi) {
        return b;
    }
    let band_lo = (measured - lead).min(0.0);
    let band_hi = (measured + lead).max(0.0);
    // Clamping both ends into [lo, hi] is monotone: the result is ordered and inside b.
    JointBox { lo: band_lo.clamp(b.lo, b.hi), hi: band_hi.clamp(b.lo, b.hi), ..b }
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
