//! No code. The dependencies in this crate's manifest ask for the features that
//! `cargo test --workspace` turns on, so that `cargo build -p xtask`, the Python
//! module's build and the tests compile the dependency graph once (docs/speed.md, "CI").
#![no_std]
