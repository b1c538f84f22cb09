//! Placeholder: the owning issue fills this subcommand.

/// Arguments.
#[derive(clap::Args, Debug)]
pub struct Args {}

/// Run.
pub fn run(_args: Args) -> anyhow::Result<()> {
    anyhow::bail!("this subcommand is not built yet")
}
