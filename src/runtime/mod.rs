//! The runtime side (feature `runtime`): the only code that uses tokio or MAVLink.
//!
//! - [`tlog`]: MAVLink telemetry logs in the standard tlog format.
//! - [`mav`]: shared MAVLink helpers (frames to/from bytes, builders, ArduPlane modes).
//! - [`companion`]: the on-board companion that plans and flies the dynamic-soaring cycle.

pub mod companion;
pub mod mav;
pub mod tlog;

/// A memory figure of this process from `/proc/self/status`, KiB (`key` as `"VmRSS:"`,
/// `"VmHWM:"`); None where /proc is not readable (not Linux).
pub fn proc_status_kib(key: &str) -> Option<u64> {
    let s = std::fs::read_to_string("/proc/self/status").ok()?;
    s.lines()
        .find(|l| l.starts_with(key))?
        .split_whitespace()
        .nth(1)?
        .parse()
        .ok()
}
