#![doc = include_str!("../README.md")]

pub mod point_mass;

pub use point_mass::PointMassExpert;
