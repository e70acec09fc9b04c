//! Collision model: capsules fixed in link frames, exact capsule–capsule signed distances,
//! external obstacles, the self-collision matrix and velocity-damper inequality rows.
//!
//! Frames: a robot capsule is given in its link's frame and posed into the world frame each
//! cycle; obstacles are given in the world frame. Distances \[m\], velocities \[m/s\].

mod capsule;

pub use capsule::{Capsule, Proximity, SegmentPoints, capsule_distance, segment_points};

#[cfg(test)]
mod tests;
