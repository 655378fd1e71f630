//! An empty build script: cargo takes a crate's build-dependencies into account only when it has
//! one, and the build-dependencies unify the features of build scripts' and proc macros' crates.

fn main() {}
