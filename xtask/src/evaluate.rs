//! `cargo xtask evaluate` (see shared spec interfaces.md).

/// Arguments of `cargo xtask evaluate`.
#[derive(clap::Args, Debug)]
pub struct Args {}

pub fn run(_args: Args) -> anyhow::Result<()> {
    anyhow::bail!("`cargo xtask evaluate` is not implemented yet")
}
