//! `dynsoar bench ...`: benchmarks that print figures. Each area owns its own function.

/// What to benchmark.
#[derive(clap::Subcommand, Debug)]
pub enum Command {
    /// The cycle optimiser: cold and warm solve times for several node counts.
    Optimizer(crate::cli::optimize::BenchArgs),
    /// Latency of the production paths: companion first plan and re-plans, `optimize`, the
    /// 24-h `day` sweep.
    Latency(crate::cli::optimize::LatencyArgs),
    /// The mission analysis: the 24-h sweep and the study.
    Mission(crate::cli::study::BenchArgs),
    /// The companion in the loop with the SITL plant: CPU, memory, latency.
    Companion(crate::cli::companion::BenchArgs),
    /// The production path against the best known cycles of the quality set.
    Quality(crate::cli::quality::BenchArgs),
    /// The companion in closed loop over a clean and a damaged link (loss, duplicates,
    /// corruption, latency).
    Link(crate::cli::robustness::LinkArgs),
    /// A long flight at speed-up: memory, lowest height, tlog rotation.
    Soak(crate::cli::robustness::SoakArgs),
}

/// Run.
pub fn run(c: Command) -> anyhow::Result<()> {
    match c {
        Command::Optimizer(a) => crate::cli::optimize::bench(a),
        Command::Latency(a) => crate::cli::optimize::bench_latency(a),
        Command::Mission(a) => crate::cli::study::bench(a),
        Command::Companion(a) => crate::cli::companion::bench(a),
        Command::Quality(a) => crate::cli::quality::bench(a),
        Command::Link(a) => crate::cli::robustness::bench_link(a),
        Command::Soak(a) => crate::cli::robustness::bench_soak(a),
    }
}
