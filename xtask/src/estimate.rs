//! `cargo xtask estimate` (see shared spec interfaces.md).

/// Arguments of `cargo xtask estimate`.
#[derive(clap::Args, Debug)]
pub struct Args {}

pub fn run(_args: Args) -> anyhow::Result<()> {
    anyhow::bail!("`cargo xtask estimate` is not implemented yet")
}
