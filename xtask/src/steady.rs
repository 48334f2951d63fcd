//! `cargo xtask steady` (see shared spec interfaces.md).

/// Arguments of `cargo xtask steady`.
#[derive(clap::Args, Debug)]
pub struct Args {}

pub fn run(_args: Args) -> anyhow::Result<()> {
    anyhow::bail!("`cargo xtask steady` is not implemented yet")
}
