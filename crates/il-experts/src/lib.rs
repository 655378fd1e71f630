#![doc = include_str!("../README.md")]

mod counting;
mod external;
mod serve;

pub use counting::{Counting, QueryCounter};
pub use external::{Encoding, ExternalExpert, ExternalExpertOptions};
pub use serve::{ReceivedQuery, ReceivedState};
