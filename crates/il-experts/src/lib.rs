#![doc = include_str!("../README.md")]

mod counting;
mod external;

pub use counting::{Counting, QueryCounter};
pub use external::{ExternalExpert, ExternalExpertOptions};
