#![doc = include_str!("../README.md")]

pub mod fetch;
pub mod invaders;
pub mod lunar_lander;
pub mod point_mass;
pub mod registry;

pub use fetch::{FetchEnv, FetchTask};
pub use invaders::{Invaders, InvadersState};
pub use lunar_lander::LunarLander;
pub use point_mass::PointMass;
pub use registry::{BoxedEnv, make_env};
