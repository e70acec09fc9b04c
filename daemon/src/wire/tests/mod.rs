//! The wire shell's tests, on the embedded robot.

mod cycle;
mod measured;
mod obstacles;

use crate::fixtures::controller;
