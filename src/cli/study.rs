//! Placeholder: the owning issue fills this subcommand.

/// Arguments.
#[derive(clap::Args, Debug)]
pub struct Args {}

/// Run.
pub fn run(_args: Args) -> anyhow::Result<()> {
    anyhow::bail!("this subcommand is not built yet")
}

/// Benchmark arguments.
#[derive(clap::Args, Debug)]
pub struct BenchArgs {}

/// Run the benchmark.
pub fn bench(_args: BenchArgs) -> anyhow::Result<()> {
    anyhow::bail!("this benchmark is not built yet")
}
