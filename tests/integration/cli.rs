//! Tests that drive the `xtask` binary as a user would.
