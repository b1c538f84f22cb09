//! # dynsoar
//!
//! Energy-optimal dynamic-soaring loiter cycles for small solar UAVs, from the models of
//! "Energy acquisition of a small solar UAV using dynamic soaring" (the paper; equation
//! numbers below are its own), as a library, a CLI and a MAVLink companion.
//!
//! ## Crate map and dependency rule
//! `physics` <- `optim` <- `config`, `mission` <- `runtime` <- the `dynsoar` binary: each
//! module uses only those to its left. `runtime` (feature `runtime`) is the only code that uses
//! tokio or MAVLink; the command line's crates (clap, indicatif, tracing-subscriber) and
//! `mission`'s flags and plot functions need the feature `cli`, the drawing itself (plotters)
//! the feature `plot`. Nothing in `physics`, `optim` or
//! `mission` names tokio, MAVLink, sockets or wall-clock time (the optimiser's own deadline
//! excepted), and the library reads no environment variables.
//!
//! Features: `default = ["runtime", "cli", "plot"]`; `cargo build --lib --no-default-features`
//! is the lean library (physics, optimiser, parameter files, mission analysis without plots),
//! `--no-default-features --features runtime` adds the companion without the CLI crates, and
//! `--no-default-features --features runtime,cli` is the companion board's binary: the whole
//! command line without the figures.
//!
//! ## Units and frames
//! SI inside, units in names (`_mps`, `_rad`, `_m`, `_w`, `_j`); degrees only at the edges
//! (parameter files, CLI, MAVLink). Frames: see [`physics`].
#![warn(missing_docs)]

pub mod config;
pub mod mission;
pub mod optim;
pub mod physics;
#[cfg(feature = "runtime")]
pub mod runtime;

pub use physics::dynamics::{Aircraft, Control, FlightModel, State};
