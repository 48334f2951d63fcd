//! `cargo xtask noise` (issue 7).

/// Arguments of `cargo xtask noise`.
#[derive(clap::Args, Debug)]
pub struct Args {}

pub fn run(_args: Args) -> anyhow::Result<()> {
    anyhow::bail!("`cargo xtask noise` is not implemented yet")
}
