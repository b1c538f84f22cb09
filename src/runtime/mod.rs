//! The runtime side (feature `runtime`): the only code that uses tokio or MAVLink.
//!
//! - [`tlog`]: MAVLink telemetry logs in the standard tlog format.

pub mod tlog;
