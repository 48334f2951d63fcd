//! `cargo xtask fit` (see shared spec interfaces.md).

/// Arguments of `cargo xtask fit`.
#[derive(clap::Args, Debug)]
pub struct Args {}

pub fn run(_args: Args) -> anyhow::Result<()> {
    anyhow::bail!("`cargo xtask fit` is not implemented yet")
}
