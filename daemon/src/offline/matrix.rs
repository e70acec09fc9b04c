//! The self-collision matrix: which link pairs get damper rows.
//!
//! Every pair of links that carry capsules is a candidate; excluded are (first reason wins):
//! - `adjacent`: joined by a joint, or through links without capsules (those are removed and
//!   their neighbours joined, as MoveIt's setup assistant does);
//! - `srdf`: listed in an SRDF's `<disable_collisions>` (any reason; links the model does not
//!   have are skipped and reported);
//! - `default`: in collision at the default configuration (q = 0, clamped into the limits);
//! - `always`: in collision in more than 95 % of the random configurations;
//! - `never`: never in collision in the random configurations (a statistical verdict: review
//!   arm–torso "never" pairs before trusting them for safety).
//!
//! Random configurations are uniform within the joint limits (continuous joints in [−π, π]),
//! from a seeded generator: the same inputs give the same matrix. Cold path.

use std::collections::BTreeMap;

use hik_config::{CollisionExclusion, CollisionMatrixFile};

use crate::collision::build::adjacent_pairs;
use crate::collision::{Capsule, capsule_distance};
use crate::rng::SplitMix64;
use crate::setup::LoadedRobot;

/// Why an SRDF could not be read.
#[derive(Debug, thiserror::Error)]
pub enum SrdfError {
    /// Not well-formed XML.
    #[error("{file}: not an SRDF: {reason}")]
    Xml {
        /// File name.
        file: String,
        /// Parser message.
        reason: String,
    },
    /// A `<disable_collisions>` without `link1`/`link2`.
    #[error("{file}: <disable_collisions> #{index} lacks link1 or link2")]
    Incomplete {
        /// File name.
        file: String,
        /// 0-based index of the element.
        index: usize,
    },
}

/// The `<disable_collisions>` entries of an SRDF: (link1, link2, reason).
///
/// # Errors
/// [`SrdfError`].
pub fn parse_srdf(text: &str, file: &str) -> Result<Vec<(String, String, String)>, SrdfError> {
    use quick_xml::events::Event;
    let mut reader = quick_xml::Reader::from_str(text);
    let mut out = Vec::new();
    let mut index = 0;
    loop {
        let ev = reader
            .read_event()
            .map_err(|e| SrdfError::Xml { file: file.to_owned(), reason: e.to_string() })?;
        match ev {
            Event::Start(e) | Event::Empty(e) if e.name().as_ref() == b"disable_collisions" => {
                let get = |key: &[u8]| -> Option<String> {
                    e.attributes()
                        .flatten()
                        .find(|a| a.key.as_ref() == key)
                        .and_then(|a| a.unescape_value().ok().map(|v| v.into_owned()))
                };
                let (l1, l2) = (get(b"link1"), get(b"link2"));
                let reason = get(b"reason").unwrap_or_default();
                match (l1, l2) {
                    (Some(a), Some(b)) => out.push((a, b, reason)),
                    _ => return Err(SrdfError::Incomplete { file: file.to_owned(), index }),
                }
                index += 1;
            }
            Event::Eof => break,
            _ => {}
        }
    }
    Ok(out)
}

/// Options of [`generate`].
#[derive(Debug, Clone)]
pub struct MatrixOptions {
    /// Random configurations.
    pub samples: usize,
    /// Seed of the configuration generator.
    pub seed: u64,
    /// SRDF text and its file name, if one is imported.
    pub srdf: Option<(String, String)>,
}

/// Result of [`generate`].
#[derive(Debug, Clone)]
pub struct MatrixReport {
    /// The file to write (exclusions with reasons).
    pub file: CollisionMatrixFile,
    /// Links carrying capsules.
    pub links: usize,
    /// Candidate pairs (links with capsules, unordered).
    pub candidate_pairs: usize,
    /// Excluded pairs per reason.
    pub excluded: BTreeMap<String, usize>,
    /// Pairs left with damper rows.
    pub enabled_pairs: usize,
    /// SRDF entries naming links the model lacks (skipped).
    pub srdf_unknown: Vec<(String, String)>,
}

fn ordered(a: &str, b: &str) -> (String, String) {
    if a <= b { (a.to_owned(), b.to_owned()) } else { (b.to_owned(), a.to_owned()) }
}

/// Generate the matrix for a loaded robot (its configured capsules).
///
/// # Errors
/// An unreadable SRDF.
pub fn generate(robot: &LoadedRobot, opts: &MatrixOptions) -> Result<MatrixReport, SrdfError> {
    let desc = &robot.description;
    let caps = &robot.config.robot.capsules;
    let mut has_capsule = vec![false; desc.links.len()];
    for c in caps {
        has_capsule[c.link] = true;
    }
    let links: Vec<usize> = (0..desc.links.len()).filter(|&l| has_capsule[l]).collect();
    let mut reason: BTreeMap<(usize, usize), String> = BTreeMap::new();
    for p in adjacent_pairs(desc, &has_capsule) {
        reason.insert(p, "adjacent".into());
    }
    let mut srdf_unknown = Vec::new();
    if let Some((text, file)) = &opts.srdf {
        for (a, b, why) in parse_srdf(text, file)? {
            match (desc.link_index(&a), desc.link_index(&b)) {
                (Some(i), Some(j)) if i != j => {
                    if has_capsule[i] && has_capsule[j] {
                        let why =
                            if why.is_empty() { "srdf".to_owned() } else { format!("srdf: {why}") };
                        reason.entry((i.min(j), i.max(j))).or_insert(why);
                    }
                }
                (Some(_), Some(_)) => {}
                _ => srdf_unknown.push((a, b)),
            }
        }
    }
    // Capsules of each link, posed by the kinematics.
    let mut kin = robot.kinematics.clone();
    let link_ids: Vec<_> =
        caps.iter().map(|c| kin.link_id(&desc.links[c.link].name).expect("capsule link")).collect();
    let local: Vec<Capsule> =
        caps.iter().map(|c| Capsule::new(c.a.into(), c.b.into(), c.radius)).collect();
    let candidates: Vec<(usize, usize)> = links
        .iter()
        .enumerate()
        .flat_map(|(i, &a)| links[i + 1..].iter().map(move |&b| (a, b)))
        .collect();
    let by_link =
        |l: usize| -> Vec<usize> { (0..caps.len()).filter(|&c| caps[c].link == l).collect() };
    let cap_pairs: Vec<Vec<(usize, usize)>> = candidates
        .iter()
        .map(|&(a, b)| {
            let (ca, cb) = (by_link(a), by_link(b));
            ca.iter().flat_map(|&x| cb.iter().map(move |&y| (x, y))).collect()
        })
        .collect();
    let mut world = local.clone();
    let colliding = |kin: &crate::model::Kinematics, world: &mut Vec<Capsule>| -> Vec<bool> {
        for (i, w) in world.iter_mut().enumerate() {
            *w = local[i].transformed(kin.link_pose(link_ids[i]));
        }
        cap_pairs
            .iter()
            .map(|ps| {
                ps.iter().any(|&(x, y)| capsule_distance(&world[x], &world[y], None).distance < 0.0)
            })
            .collect()
    };
    let limits: Vec<(f64, f64)> = kin
        .limits()
        .iter()
        .map(|l| {
            let lo = if l.lower.is_finite() { l.lower } else { -std::f64::consts::PI };
            let hi = if l.upper.is_finite() { l.upper } else { std::f64::consts::PI };
            (lo, hi)
        })
        .collect();
    // q holds the controlled joints only (a floating base is posed apart: identity here).
    let mut q = vec![0.0; kin.nq()];
    for (i, (lo, hi)) in limits.iter().enumerate() {
        q[i] = 0f64.clamp(*lo, *hi);
    }
    kin.update(&q);
    let at_default = colliding(&kin, &mut world);
    let mut hits = vec![0usize; candidates.len()];
    let mut r = SplitMix64::new(opts.seed);
    for _ in 0..opts.samples {
        for (i, (lo, hi)) in limits.iter().enumerate() {
            q[i] = r.uniform(*lo, *hi);
        }
        kin.update(&q);
        for (h, c) in hits.iter_mut().zip(colliding(&kin, &mut world)) {
            *h += usize::from(c);
        }
    }
    for (k, &(a, b)) in candidates.iter().enumerate() {
        if reason.contains_key(&(a, b)) {
            continue;
        }
        let why = if at_default[k] {
            Some("default")
        } else if opts.samples > 0 && hits[k] as f64 > 0.95 * opts.samples as f64 {
            Some("always")
        } else if opts.samples > 0 && hits[k] == 0 {
            Some("never")
        } else {
            None
        };
        if let Some(w) = why {
            reason.insert((a, b), w.into());
        }
    }
    let mut excluded: BTreeMap<String, usize> = BTreeMap::new();
    let mut exclude = Vec::new();
    for ((a, b), why) in &reason {
        let key = why.split(':').next().unwrap_or(why).to_owned();
        *excluded.entry(key).or_default() += 1;
        let (l1, l2) = ordered(&desc.links[*a].name, &desc.links[*b].name);
        exclude.push(CollisionExclusion { link1: l1, link2: l2, reason: why.clone() });
    }
    let enabled = candidates.len() - reason.len();
    Ok(MatrixReport {
        file: CollisionMatrixFile {
            robot: robot.source_name.clone(),
            samples: opts.samples,
            seed: opts.seed,
            exclude,
        },
        links: links.len(),
        candidate_pairs: candidates.len(),
        excluded,
        enabled_pairs: enabled,
        srdf_unknown,
    })
}
