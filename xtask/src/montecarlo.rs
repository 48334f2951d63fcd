//! `cargo xtask montecarlo` (issue 7).

/// Arguments of `cargo xtask montecarlo`.
#[derive(clap::Args, Debug)]
pub struct Args {}

pub fn run(_args: Args) -> anyhow::Result<()> {
    anyhow::bail!("`cargo xtask montecarlo` is not implemented yet")
}
