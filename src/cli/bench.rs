//! `dynsoar bench ...`: benchmarks that print figures. Each area owns its own function.

/// What to benchmark.
#[derive(clap::Subcommand, Debug)]
pub enum Command {
    /// The cycle optimiser: cold and warm solve times for several node counts.
    Optimizer(crate::cli::optimize::BenchArgs),
    /// The mission analysis: the 24-h sweep and the study.
    Mission(crate::cli::study::BenchArgs),
    /// The companion in the loop with the SITL plant: CPU, memory, latency.
    Companion(crate::cli::companion::BenchArgs),
    /// The production path against the best known cycles of the quality set.
    Quality(crate::cli::quality::BenchArgs),
}

/// Run.
pub fn run(c: Command) -> anyhow::Result<()> {
    match c {
        Command::Optimizer(a) => crate::cli::optimize::bench(a),
        Command::Mission(a) => crate::cli::study::bench(a),
        Command::Companion(a) => crate::cli::companion::bench(a),
        Command::Quality(a) => crate::cli::quality::bench(a),
    }
}
