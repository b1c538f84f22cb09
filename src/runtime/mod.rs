//! The runtime side (feature `runtime`): the only code that uses tokio or MAVLink.
//!
//! - [`tlog`]: MAVLink telemetry logs in the standard tlog format.
//! - [`mav`]: shared MAVLink helpers (frames to/from bytes, builders, ArduPlane modes).
//! - [`companion`]: the on-board companion that plans and flies the dynamic-soaring cycle.

pub mod companion;
pub mod mav;
pub mod tlog;
