//! Workspace-level tests live in `integration/`.
