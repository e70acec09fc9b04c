//! A pair's contacts: the minimiser and the two ends of a flat stretch (see the docs of
//! [`super`]), their fading weight, and the refresh of a contact's damper state.

use nalgebra::Vector3;

use super::PairStatus;
use crate::collision::DamperParams;
use crate::collision::capsule::{Capsule, Proximity, capsule_distance};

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
pub(super) fn refresh_ends(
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

pub(super) fn refresh(st: &mut PairStatus, prox: Proximity, params: &DamperParams) {
    refresh_raised(st, prox, params, 0.0);
}

/// [`refresh`] with the damper seeing the distance raised by `raise` (a fading end contact).
pub(super) fn refresh_raised(
    st: &mut PairStatus,
    prox: Proximity,
    params: &DamperParams,
    raise: f64,
) {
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
