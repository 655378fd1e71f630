#![doc = include_str!("../README.md")]

pub mod point_mass;
pub mod registry;

pub use point_mass::PointMassExpert;
pub use registry::{BoxedExpert, make_expert};
