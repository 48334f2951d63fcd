//! `cargo xtask pipeline` (see shared spec interfaces.md).

/// Arguments of `cargo xtask pipeline`.
#[derive(clap::Args, Debug)]
pub struct Args {}

pub fn run(_args: Args) -> anyhow::Result<()> {
    anyhow::bail!("`cargo xtask pipeline` is not implemented yet")
}
