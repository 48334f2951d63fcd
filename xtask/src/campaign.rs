//! `cargo xtask campaign` (see shared spec interfaces.md).

/// Arguments of `cargo xtask campaign`.
#[derive(clap::Args, Debug)]
pub struct Args {}

pub fn run(_args: Args) -> anyhow::Result<()> {
    anyhow::bail!("`cargo xtask campaign` is not implemented yet")
}
