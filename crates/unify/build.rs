//! Nothing to build: the build script exists so that the host dependency in
//! Cargo.toml (syn with pyo3's features) takes part in the feature resolution.
fn main() {}
