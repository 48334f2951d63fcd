//! One integration-test binary for the workspace; each module guards one cross-crate behaviour.
mod cli;
