//! The drive limits' properties: the box is never empty along its own commands, the brakes
//! stay in it, the closed forms against their sums.

use super::jerk::Steps;
use super::*;
use crate::rng::SplitMix64;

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

/// A period and a joint's position, velocity and acceleration limits, drawn from `uniform`.
fn random_joint(uniform: &mut impl FnMut() -> f64) -> (f64, f64, f64, f64, f64) {
    let dt = 1.0 / [100.0, 250.0, 500.0, 1000.0, 4000.0][(uniform() * 5.0) as usize % 5];
    let lower = -3.0 * uniform();
    let upper = lower + 1e-3 + 3.0 * uniform().powi(2);
    let vmax = 0.05 + 3.0 * uniform();
    let accel = 0.2 + 50.0 * uniform().powi(2);
    (dt, lower, upper, vmax, accel)
}

/// `joint_box_lagged` as it was before it skipped the braking bounds of sides that cannot
/// bind: every bound computed.
#[allow(clippy::too_many_arguments)]
fn joint_box_every_bound(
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
        let v = prev.clamp(-vmax, vmax);
        (lo, hi) = (v, v);
        status = BoxStatus::AccelerationGaveWay;
    }
    let mu = 1e-11 * (1.0 + q.abs() + lower.abs().min(upper.abs()));
    let plo = -braking_velocity_after(q - lower - mu, accel, dt, wait);
    let phi = braking_velocity_after(upper - q - mu, accel, dt, wait);
    let position_binds = phi < hi || plo > lo;
    let plo_g = -braking_velocity_after(q - lower, accel, dt, wait);
    let phi_g = braking_velocity_after(upper - q, accel, dt, wait);
    if lo > phi_g || hi < plo_g {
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

/// The box is the one with every braking bound computed, bit for bit, from any state: near
/// and far from the limits, past them, beyond the velocity limit, with and without a wait,
/// and with non-finite inputs.
#[test]
fn skipping_the_bounds_that_cannot_bind_changes_no_box() {
    let mut rng = SplitMix64::new(0x5EED_B0C5);
    let mut uniform = move || rng.uniform(0.0, 1.0);
    let (mut skipped, mut cases) = (0usize, 0usize);
    for i in 0..200_000 {
        let (dt, lower, upper, vmax, accel) = random_joint(&mut uniform);
        let wait = match i % 3 {
            0 => 0.0,
            1 => (10.0 * uniform()).floor(),
            _ => 10.0 * uniform(),
        };
        // Positions within, at and a little past the limits; commands up to beyond v_max.
        let span = upper - lower;
        let q = match i % 5 {
            0 => lower + 1e-6 * span * uniform(),
            1 => upper - 1e-6 * span * uniform(),
            2 => lower - 0.05 * span * uniform(),
            _ => lower + span * (-0.02 + 1.04 * uniform()),
        };
        let prev = vmax * (-1.2 + 2.4 * uniform());
        let a = joint_box_lagged(q, prev, lower, upper, vmax, accel, dt, wait);
        let b = joint_box_every_bound(q, prev, lower, upper, vmax, accel, dt, wait);
        assert_eq!(
            (a.lo.to_bits(), a.hi.to_bits(), a.position_binds, a.status),
            (b.lo.to_bits(), b.hi.to_bits(), b.position_binds, b.status),
            "q {q} prev {prev} in [{lower}, {upper}] vmax {vmax} a {accel} dt {dt} wait {wait}"
        );
        let (lo, hi) = ((prev - accel * dt).max(-vmax), (prev + accel * dt).min(vmax));
        skipped +=
            usize::from(lo >= 0.0 || room_suffices(q - lower, -lo, accel, dt, wait) || hi <= 0.0);
        cases += 1;
    }
    // The shortcut is taken on most sides (it is what saves the time).
    assert!(skipped > cases / 2, "{skipped} of {cases}");
    for (q, prev) in [(f64::NAN, 0.0), (0.0, f64::NAN), (f64::INFINITY, 0.5), (0.0, f64::INFINITY)]
    {
        let a = joint_box_lagged(q, prev, -1.0, 1.0, 2.0, 10.0, 1e-3, 5.0);
        let b = joint_box_every_bound(q, prev, -1.0, 1.0, 2.0, 10.0, 1e-3, 5.0);
        assert_eq!(
            (a.lo.to_bits(), a.hi.to_bits(), a.position_binds, a.status),
            (b.lo.to_bits(), b.hi.to_bits(), b.position_binds, b.status),
            "q {q} prev {prev}"
        );
    }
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
        let (dt, lower, upper, vmax, accel) = random_joint(&mut uniform);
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
            assert!(b.lo <= v && v <= b.hi, "case {case}: stop {v} outside [{}, {}]", b.lo, b.hi);
            q += v * dt;
            m = Motion { v, step: v - m.v };
            n += 1;
            assert!(n < 100_000, "case {case}: no stop");
        }
        assert!(q <= upper + 1e-12 && q >= lower - 1e-12);
    }
}

/// Where `pair_stops_within` says a pair stops within its room from v, the braking bound
/// computed in full allows at least v (so skipping it changes no row), and it says so for
/// most pairs far from their safety distance.
#[test]
fn a_pair_that_surely_stops_is_one_whose_braking_bound_allows_it() {
    use hik_config::resolved::JointLimits;
    let mut rng = SplitMix64::new(0x00B4_A4E5);
    let mut uniform = move || rng.uniform(0.0, 1.0);
    let (mut said, mut far, mut far_said) = (0usize, 0usize, 0usize);
    for i in 0..100_000 {
        let n = 1 + (uniform() * 12.0) as usize;
        let dt = 1.0 / [100.0, 250.0, 1000.0, 4000.0][(uniform() * 4.0) as usize % 4];
        let limits: Vec<JointLimits> = (0..n)
            .map(|_| JointLimits {
                lower: -3.0,
                upper: 3.0,
                velocity: 2.0,
                acceleration: 0.5 + 40.0 * uniform(),
                jerk: if i % 2 == 0 { f64::INFINITY } else { 500.0 + 10_000.0 * uniform() },
            })
            .collect();
        let row: Vec<f64> =
            (0..n).map(|_| if uniform() < 0.2 { 0.0 } else { 0.8 * (uniform() - 0.5) }).collect();
        let room = 0.5 * uniform().powi(2);
        let v = 2.0 * uniform().powi(2);
        let (a_pair, wait) = pair_acceleration(&row, &limits, dt);
        let sure = pair_stops_within(&row, &limits, dt, room, v);
        if sure {
            said += 1;
            assert!(a_pair > 0.0 && a_pair.is_finite());
            let b = braking_velocity_after(room, a_pair, dt, wait);
            assert!(b >= v, "b {b} < v {v}: row {row:?} room {room} dt {dt}");
        }
        if a_pair > 0.0 && braking_velocity_after(room, a_pair, dt, wait) > 4.0 * v + 0.1 {
            far += 1;
            far_said += usize::from(sure);
        }
    }
    assert!(said > 0 && far_said > far / 2, "{said} said, {far_said} of {far} far ones");
    let l = [JointLimits::with_conservative_rates(-1.0, 1.0, 2.0)];
    assert!(!pair_stops_within(&[0.0], &l, 1e-3, 1.0, 0.1), "a zero row");
    assert!(!pair_stops_within(&[1.0], &l, 1e-3, f64::NAN, 0.1));
    assert!(!pair_stops_within(&[1.0], &l, 1e-3, 1.0, f64::NAN));
    assert!(!pair_stops_within(&[f64::NAN], &l, 1e-3, 1.0, 0.1));
}
