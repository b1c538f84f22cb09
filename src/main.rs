//! `dynsoar`: the command-line front end. Wiring only; the work is in the library.
#![allow(missing_docs)]

mod cli;

use clap::{Parser, Subcommand};

/// Energy-optimal dynamic soaring for small solar UAVs: models, the on-board cycle optimiser,
/// mission analysis, and the MAVLink companion that flies it.
#[derive(Parser)]
#[command(name = "dynsoar", version, about, long_about = None, propagate_version = true)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Sun position and irradiance: accurate ephemeris (lat/lon/UTC) or the paper's eqs. 2-3.
    Sun(cli::sun::Args),
    /// Parameter files: validate them.
    #[command(subcommand)]
    Params(cli::params::Command),
    /// Aircraft files: identify one from a flight log.
    #[command(subcommand)]
    Aircraft(cli::aircraft::Command),
    /// Optimise one periodic dynamic-soaring loiter cycle (paper section 4.1).
    Optimize(cli::optimize::Args),
    /// Attitude maps of eq. 28: wind, solar and total power over heading and flight-path angle.
    AttitudeMap(cli::attitude_map::Args),
    /// Optimised cycles through one day, with and without dynamic soaring (Fig. 17).
    Day(cli::day::Args),
    /// Battery energy over a multi-day mission with and without dynamic soaring (Fig. 19).
    Mission(cli::mission::Args),
    /// Minimum mass of the solar power system, eqs. 16-19 (Table 3, Fig. 20).
    Size(cli::size::Args),
    /// Reproduce the paper's Tables 3-6 in one run.
    Study(cli::study::Args),
    /// Run the on-board companion: read wind and sun over MAVLink, plan, fly the cycle.
    Companion(cli::companion::Args),
    /// Logs: summarise a tlog.
    #[command(subcommand)]
    Log(cli::log::Command),
    /// A whole simulated flight: SITL plant + companion on loopback UDP, with summary and plot.
    Demo(cli::demo::Args),
    /// The cycle atlas under params/atlas/: build it (slow search), check a file.
    #[command(subcommand)]
    Atlas(cli::atlas::Command),
    /// Benchmarks that print figures (solver, mission sweeps, companion, quality).
    #[command(subcommand)]
    Bench(cli::bench::Command),
    /// The quality condition set and its slow best-known search (docs/quality.md).
    #[command(subcommand)]
    Quality(cli::quality::Command),
}

/// Exit status of a process killed by SIGPIPE (128 + 13), what `yes | head` reports.
const EXIT_BROKEN_PIPE: i32 = 141;

/// Standard output closed by the reader (`dynsoar ... | head`): Rust ignores SIGPIPE, so
/// `println!` would panic; end quietly with the SIGPIPE status instead, like other Unix tools.
fn quiet_broken_pipe() {
    let default = std::panic::take_hook();
    std::panic::set_hook(Box::new(move |info| {
        let p = info.payload();
        let msg = p
            .downcast_ref::<String>()
            .map(String::as_str)
            .or_else(|| p.downcast_ref::<&str>().copied())
            .unwrap_or("");
        if msg.contains("Broken pipe") {
            std::process::exit(EXIT_BROKEN_PIPE);
        }
        default(info);
    }));
}

fn main() -> std::process::ExitCode {
    quiet_broken_pipe();
    // Library events (e.g. the SQP's per-iteration trace) under RUST_LOG; warnings by default.
    cli::companion::init_tracing();
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Sun(a) => cli::sun::run(a),
        Command::Params(c) => cli::params::run(c),
        Command::Aircraft(c) => cli::aircraft::run(c),
        Command::Optimize(a) => cli::optimize::run(a),
        Command::AttitudeMap(a) => cli::attitude_map::run(a),
        Command::Day(a) => cli::day::run(a),
        Command::Mission(a) => cli::mission::run(a),
        Command::Size(a) => cli::size::run(a),
        Command::Study(a) => cli::study::run(a),
        Command::Companion(a) => cli::companion::run(a),
        Command::Log(c) => cli::log::run(c),
        Command::Demo(a) => cli::demo::run(a),
        Command::Atlas(c) => cli::atlas::run(c),
        Command::Bench(c) => cli::bench::run(c),
        Command::Quality(c) => cli::quality::run(c),
    };
    match result {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            std::process::ExitCode::FAILURE
        }
    }
}
