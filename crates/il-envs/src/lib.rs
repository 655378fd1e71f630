#![doc = include_str!("../README.md")]

pub mod point_mass;
pub mod registry;

pub use point_mass::PointMass;
pub use registry::{BoxedEnv, make_env};
