//! The runtime side (feature `runtime`): the only code that uses tokio or MAVLink.
//!
//! - [`tlog`]: MAVLink telemetry logs in the standard tlog format.
//! - [`mav`]: shared MAVLink helpers (frames to/from bytes, builders, ArduPlane modes).

pub mod mav;
pub mod tlog;
