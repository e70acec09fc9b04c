//! `[collision]`: distances, speeds, capacities, per-group overrides, the matrix file.

use crate::error::ConfigErrorKind as K;
use crate::facts::RobotFacts;

use super::Sink;

/// Largest sensible distance in the collision section \[m\].
const MAX_COLLISION_DISTANCE: f64 = 10.0;
/// Largest sensible speed in the collision section \[m/s\].
const MAX_COLLISION_SPEED: f64 = 100.0;
/// Largest row / obstacle capacity.
const MAX_COLLISION_CAPACITY: usize = 4096;

pub(super) fn resolve_collision(
    c: &crate::collision::CollisionSection,
    facts: &RobotFacts,
    s: &mut Sink<'_>,
) -> crate::collision::ResolvedCollision {
    use crate::collision::{DamperValues, ResolvedCollision, ResolvedOverride};
    let check = |s: &mut Sink<'_>, key: &str, v: f64, max: f64, positive: bool| {
        let ok = v.is_finite() && v <= max && if positive { v > 0.0 } else { v >= 0.0 };
        if !ok {
            let lo = if positive { "(0" } else { "[0" };
            s.push(
                format!("collision.{key}"),
                K::OutOfRange { value: v, expected: format!("a value in {lo}, {max}]") },
            );
        }
    };
    check(s, "safety-distance", c.safety_distance, MAX_COLLISION_DISTANCE, false);
    check(s, "influence-distance", c.influence_distance, MAX_COLLISION_DISTANCE, true);
    check(s, "approach-speed", c.approach_speed, MAX_COLLISION_SPEED, true);
    check(s, "max-separation-speed", c.max_separation_speed, MAX_COLLISION_SPEED, false);
    check(s, "hysteresis", c.hysteresis, MAX_COLLISION_DISTANCE, false);
    for (key, v) in [("max-rows", c.max_rows), ("max-obstacles", c.max_obstacles)] {
        if v > MAX_COLLISION_CAPACITY {
            s.push(
                format!("collision.{key}"),
                K::OutOfRange {
                    value: v as f64,
                    expected: format!("at most {MAX_COLLISION_CAPACITY}"),
                },
            );
        }
    }
    let base = DamperValues {
        safety_distance: c.safety_distance,
        influence_distance: c.influence_distance,
        approach_speed: c.approach_speed,
        max_separation_speed: c.max_separation_speed,
        hysteresis: c.hysteresis,
    };
    let ordered = |s: &mut Sink<'_>, key: String, v: &DamperValues| {
        if v.influence_distance <= v.safety_distance {
            s.push(
                key,
                K::OutOfRange {
                    value: v.influence_distance,
                    expected: format!(
                        "an influence distance above the safety distance {} m",
                        v.safety_distance
                    ),
                },
            );
        }
    };
    ordered(s, "collision.influence-distance".into(), &base);
    let apply = |s: &mut Sink<'_>, key: &str, d: Option<f64>, i: Option<f64>, x: Option<f64>| {
        let mut v = base;
        for (field, val, max, positive) in [
            ("safety-distance", d, MAX_COLLISION_DISTANCE, false),
            ("influence-distance", i, MAX_COLLISION_DISTANCE, true),
            ("approach-speed", x, MAX_COLLISION_SPEED, true),
        ] {
            if let Some(val) = val {
                let ok =
                    val.is_finite() && val <= max && if positive { val > 0.0 } else { val >= 0.0 };
                if !ok {
                    s.push(
                        format!("{key}.{field}"),
                        K::OutOfRange { value: val, expected: format!("a value in [0, {max}]") },
                    );
                }
            }
        }
        v.safety_distance = d.unwrap_or(v.safety_distance);
        v.influence_distance = i.unwrap_or(v.influence_distance);
        v.approach_speed = x.unwrap_or(v.approach_speed);
        ordered(s, format!("{key}.influence-distance"), &v);
        v
    };
    let o = &c.obstacles;
    let obstacles =
        apply(s, "collision.obstacles", o.safety_distance, o.influence_distance, o.approach_speed);
    let mut overrides = Vec::new();
    for (k, ov) in c.overrides.iter().enumerate() {
        let key = format!("collision.override[{k}]");
        let mut groups = [Vec::new(), Vec::new()];
        for (g, (field, names)) in
            [("links1", &ov.links1), ("links2", &ov.links2)].into_iter().enumerate()
        {
            if names.is_empty() {
                s.push(format!("{key}.{field}"), K::Urdf("an empty link group".into()));
            }
            for (i, n) in names.iter().enumerate() {
                match facts.link_index(n) {
                    Some(l) => groups[g].push(l),
                    None => {
                        s.push(format!("{key}.{field}[{i}]"), K::UnknownLink { name: n.clone() })
                    }
                }
            }
        }
        let values = apply(s, &key, ov.safety_distance, ov.influence_distance, ov.approach_speed);
        let [links1, links2] = groups;
        overrides.push(ResolvedOverride { links1, links2, values });
    }
    ResolvedCollision {
        defaults: base,
        obstacles,
        overrides,
        max_rows: c.max_rows,
        max_obstacles: c.max_obstacles,
        matrix: c.matrix.clone(),
    }
}
