//! Obstacle messages checked; obstacles by id with a time to live (stable slots, expiry).

use hik_shm_types::{ObstacleMsg, ShapeCode};

use crate::collision::{ObstacleTable, Shape};
use crate::wire::{ObstacleRefusal, apply_obstacle, obstacle_from_msg};

fn sphere(id: u32, x: f64, ttl: f64) -> ObstacleMsg {
    ObstacleMsg::sphere(id, 0.1, [x, 0.0, 0.0], ttl)
}

#[test]
fn messages_are_checked() {
    let ok = sphere(1, 0.0, 1.0);
    assert!(obstacle_from_msg(&ok).is_ok());
    let bad = |f: &dyn Fn(&mut ObstacleMsg)| {
        let mut m = ok;
        f(&mut m);
        obstacle_from_msg(&m)
    };
    assert_eq!(bad(&|m| m.shape = 0), Err(ObstacleRefusal::BadShape));
    assert_eq!(bad(&|m| m.size[0] = -0.1), Err(ObstacleRefusal::Invalid));
    assert_eq!(bad(&|m| m.size[0] = 0.0), Err(ObstacleRefusal::Invalid));
    assert_eq!(bad(&|m| m.size[0] = 1e9), Err(ObstacleRefusal::Invalid));
    assert_eq!(bad(&|m| m.position[2] = f64::NAN), Err(ObstacleRefusal::Invalid));
    assert_eq!(bad(&|m| m.orientation = [0.0; 4]), Err(ObstacleRefusal::Invalid));
    assert_eq!(bad(&|m| m.linear_velocity[0] = f64::INFINITY), Err(ObstacleRefusal::Invalid));
    assert_eq!(bad(&|m| m.ttl_s = f64::NAN), Err(ObstacleRefusal::Invalid));
    // Unused size entries of a sphere do not matter; a box needs all three.
    assert!(bad(&|m| m.size[2] = f64::NAN).is_ok());
    assert_eq!(
        bad(&|m| {
            m.shape = ShapeCode::Box as u32;
            m.size = [0.1, 0.1, -1.0];
        }),
        Err(ObstacleRefusal::Invalid)
    );
    // Orientation is normalised; a capsule reads radius then half length.
    let mut c = ok;
    c.shape = ShapeCode::Capsule as u32;
    c.size = [0.05, 0.2, 0.0];
    c.orientation = [0.0, 0.0, 2.0, 2.0];
    let o = obstacle_from_msg(&c).unwrap();
    assert_eq!(o.shape, Shape::Capsule { radius: 0.05, half_length: 0.2 });
    let r = o.pose.rotation.matrix();
    assert!((r * r.transpose() - nalgebra::Matrix3::identity()).norm() < 1e-12);
}

#[test]
fn ids_keep_their_slots_and_expire() {
    let mut t = ObstacleTable::new(3);
    apply_obstacle(&mut t, &sphere(10, 1.0, 1.0), 0.0).unwrap();
    apply_obstacle(&mut t, &sphere(11, 2.0, 2.0), 0.0).unwrap();
    apply_obstacle(&mut t, &sphere(12, 3.0, 3.0), 0.0).unwrap();
    assert_eq!(apply_obstacle(&mut t, &sphere(13, 4.0, 1.0), 0.0), Err(ObstacleRefusal::Full));
    // Refreshing an id moves it in its own slot.
    apply_obstacle(&mut t, &sphere(11, 2.5, 2.0), 0.5).unwrap();
    assert_eq!(t.obstacles()[1].pose.translation.vector.x, 2.5);
    // Removing the middle one leaves a parked hole: the others keep their slots.
    apply_obstacle(&mut t, &sphere(11, 0.0, 0.0), 0.6).unwrap();
    assert_eq!(t.len(), 2);
    assert_eq!(t.obstacles().len(), 3);
    assert_eq!(t.obstacles()[2].pose.translation.vector.x, 3.0);
    assert!(t.obstacles()[1].pose.translation.vector.x > 1e5, "parked far away");
    // Expiry at reception + ttl.
    assert_eq!(t.expire(0.99), 0);
    assert_eq!(t.expire(1.0), 1);
    assert_eq!(t.obstacles().len(), 3, "slot 2 still in use");
    assert_eq!(t.expire(3.0), 1);
    assert!(t.is_empty() && t.obstacles().is_empty());
    // Removing an unknown id is not an error.
    assert_eq!(apply_obstacle(&mut t, &sphere(99, 0.0, -1.0), 3.0), Ok(()));
}

#[test]
fn the_table_takes_only_valid_obstacles() {
    use crate::collision::{Obstacle, TableRefusal};
    use nalgebra::{IsometryMatrix3, Rotation3, Translation3};
    let at =
        |x: f64| IsometryMatrix3::from_parts(Translation3::new(x, 0.0, 0.0), Rotation3::identity());
    let mut t = ObstacleTable::new(2);
    let bad = Obstacle::fixed(Shape::Sphere { radius: 0.1 }, at(f64::NAN));
    assert_eq!(t.set(1, bad, 1.0), Err(TableRefusal::Invalid));
    let negative = Obstacle::fixed(Shape::Sphere { radius: -0.1 }, at(0.5));
    assert_eq!(t.set(1, negative, 1.0), Err(TableRefusal::Invalid));
    assert!(t.is_empty() && t.obstacles().is_empty(), "nothing taken");
    t.set(1, Obstacle::fixed(Shape::Sphere { radius: 0.1 }, at(0.5)), 1.0).unwrap();
    // A refused refresh leaves the live obstacle as it was.
    assert_eq!(t.set(1, bad, 2.0), Err(TableRefusal::Invalid));
    assert_eq!(t.len(), 1);
    assert_eq!(t.obstacles()[0].pose.translation.vector.x, 0.5);
    assert_eq!(t.expire(1.0), 1, "the expiry of the refused refresh was not taken");
}
