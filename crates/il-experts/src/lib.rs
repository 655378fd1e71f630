#![doc = include_str!("../README.md")]

pub mod counting;
pub mod external;
pub mod fetch;
pub mod invaders;
pub mod lunar_lander;
pub mod point_mass;
pub mod registry;

pub use counting::{Counting, QueryCounter};
pub use external::{ExternalExpert, ExternalExpertOptions};
pub use fetch::FetchExpert;
pub use invaders::InvadersExpert;
pub use lunar_lander::LunarLanderHeuristic;
pub use point_mass::PointMassExpert;
pub use registry::{BoxedExpert, make_expert};
