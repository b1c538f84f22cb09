//! # dynsoar
//!
//! Energy-optimal dynamic-soaring loiter cycles for small solar UAVs, from the models of
//! "Energy acquisition of a small solar UAV using dynamic soaring" (the paper; equation
//! numbers below are its own), as a library, a CLI and a MAVLink companion.
//!
//! ## Crate map and dependency rule
//! `physics` <- `config` <- `optim` <- `mission`; `runtime` (feature `runtime`, the only code
//! that uses tokio or MAVLink) sits on top. Nothing in `physics`, `optim` or `mission` names
//! tokio, MAVLink, sockets or wall-clock time (the optimiser's own deadline excepted).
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
