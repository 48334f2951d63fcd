//! `cargo xtask train` (see shared spec interfaces.md).

/// Arguments of `cargo xtask train`.
#[derive(clap::Args, Debug)]
pub struct Args {}

pub fn run(_args: Args) -> anyhow::Result<()> {
    anyhow::bail!("`cargo xtask train` is not implemented yet")
}
