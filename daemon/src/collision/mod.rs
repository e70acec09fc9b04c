//! Collision model: capsules fixed in link frames, exact capsule–capsule signed distances,
//! external obstacles, the self-collision matrix and velocity-damper inequality rows.
//!
//! Frames: a robot capsule is given in its link's frame and posed into the world frame each
//! cycle; obstacles are given in the world frame. Distances \[m\], velocities \[m/s\].

pub mod build;
mod capsule;
mod damper;
pub mod fit;
mod model;
mod obstacle;
pub mod table;

pub use capsule::{Capsule, Proximity, SegmentPoints, capsule_distance, segment_points};
pub use damper::DamperParams;
pub use model::{
    Body, CONTACT_FADE, CONTACT_SEPARATION, CONTACTS, CollisionCounts, CollisionModel,
    ObstacleError, PairStatus, SelfPair, capsule_contacts, end_is_distinct, end_weight, overlap_on,
};
pub use obstacle::{Obstacle, Shape, obstacle_distance};
pub use table::{ObstacleTable, TableRefusal};

#[cfg(test)]
mod tests;
