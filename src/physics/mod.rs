//! The paper's physics: wind shear, sun, solar panels, aerodynamics, the eq. 7 point-mass
//! dynamics, energy bookkeeping, the battery and mass sizing, and the shared RK4 integrator.
//!
//! Nothing here knows about MAVLink, tokio, sockets or wall-clock time.
//!
//! # Frames
//! - **Paper / wind-aligned frame** (eq. 7): `x` along the wind (downwind), `y` 90 deg to the
//!   left of downwind (seen from above), `h` up; right-handed. The heading `psi` is measured
//!   from `+y` toward `+x`, so the ground velocity is
//!   `(V cos(gamma) sin(psi) + V_w, V cos(gamma) cos(psi), V sin(gamma))`.
//!   For the paper's case (wind from the north) `x` = south, `y` = east (docs/paper-notes.md).
//! - **ENU**: east, north, up at the aircraft; sun vectors from the ephemeris are given here.
//! - **NED**: north, east, down, used on the MAVLink side only.
//!
//! # References
//! `[paper]` "Energy acquisition of a small solar UAV using dynamic soaring"; equation, table
//! and section numbers as printed there. `docs/paper-notes.md` lists what the paper leaves
//! open or gets wrong and what dynsoar does about each point.

pub mod aero;
pub mod atmosphere;
pub mod attitude;
pub mod battery;
pub mod constants;
pub mod dynamics;
pub mod energy;
pub mod ephemeris;
pub mod frames;
pub mod integrate;
pub mod loiter;
pub mod solar;
pub mod sun;
pub mod wind;

/// The scalar type the models are generic over: `f64`, or a forward-mode dual number of
/// `num-dual` for exact derivatives.
pub trait Scalar: num_dual::DualNum<f64> + Copy {}
impl<T: num_dual::DualNum<f64> + Copy> Scalar for T {}
