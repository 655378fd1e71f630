//! Cross-crate tests of the qe-dagger workspace, in one test binary (one module per area).

mod architecture;
mod common;
mod errors;
mod invaders_cnn;
mod loop_end_to_end;
