//! The on-board companion: reads wind and solar state over MAVLink, plans the periodic
//! dynamic-soaring cycle on a blocking worker, and flies it by streaming SET_ATTITUDE_TARGET
//! to the autopilot in GUIDED.
//!
//! # Structure
//! - A reader task receives raw frames (`recv_raw`, so the tlog gets the exact bytes),
//!   decodes them and hands them to the control task over a channel.
//! - The control task ([`Companion`]) is a synchronous state machine fed with messages and
//!   clock ticks; it queues outgoing messages, which the async loop sends. Planning runs on
//!   `tokio::task::spawn_blocking` with a deadline; results come back over a channel.
//! - Every setpoint is computed when an ATTITUDE arrives (requested at `state_rate_hz`, so
//!   the stream runs at that rate in flight time whatever the SITL speed-up), and when a
//!   new WIND sample changes the wind direction.
//!
//! # Time
//! All timeouts are in flight time: the autopilot's `time_boot_ms` extrapolated with the
//! measured ratio of its clock to the wall clock (1 on a real aircraft, N under a SITL at
//! speed-up N). Heartbeats, telemetry, the 3 s link-loss timeout and re-plan intervals use
//! it.
//!
//! # Safety
//! Steering is engaged only in GUIDED, with `DS_ENABLE` (or `--engage`), a converged plan
//! that gains over the no-wind plan, and the state inside the envelope; it stops at once on
//! a mode change, link/heartbeat loss, low height, `DS_ENABLE = 0` or loss of a valid plan,
//! with a STATUSTEXT saying why. The autopilot's GUIDED timeout then returns it to its own
//! loiter.
//!
//! # Sensing
//! The wind profile is fitted ([`profile_fit`]) from the companion's own wind triangle (GPS
//! velocity minus air velocity, [`wind_estimate`]) at the state rate; the autopilot's WIND
//! is the fallback and a cross-check ([`sensing`]). While the fit cannot identify the
//! profile's shape, the companion flies a profile survey in GUIDED ([`survey`]) before it
//! decides. The floor is `DS_HMIN` plus a margin from the height source's accuracy (a valid
//! downward rangefinder's when there is one) and the shortfall below the plan observed while
//! engaged ([`height`]); the pull-out check integrates the attitude and lift response
//! measured on this aircraft ([`response`]). Without an MPPT BATTERY_STATUS instance the
//! solar input is the sun model alone.

pub mod core;
pub mod engagement;
pub mod estimator;
pub mod height;
pub mod limits;
pub mod lockstep;
pub mod output;
pub mod params;
pub mod plan;
pub mod planner;
pub mod policy;
pub mod profile_fit;
pub mod response;
#[cfg(test)]
mod scripted;
pub mod sensing;
mod shell;
pub mod survey;
pub mod tap;
pub mod tracker;
pub mod vehicle;
pub mod wind_estimate;

pub use self::core::Companion;
pub use engagement::{DsState, Engagement, Wait};
pub use shell::{check, run, CheckReport};

use crate::config::aircraft::AircraftFile;
use crate::config::companion::CompanionFile;
use std::path::PathBuf;

/// ArduPlane GUIDED custom mode.
pub const PLANE_MODE_GUIDED: u32 = 15;
/// ArduPlane LOITER custom mode.
pub const PLANE_MODE_LOITER: u32 = 12;

/// Height above the steering floor (m) that the aircraft and its predicted pull-out must
/// have to engage, and to end a recovery.
pub const ENGAGE_MARGIN_M: f64 = 1.0;

/// Shortest recovery after a disengagement in GUIDED, s of flight time.
pub const RECOVERY_MIN_S: f64 = 0.5;
/// Longest recovery, s of flight time: then the autopilot's navigation takes over (after its
/// GUID_TIMEOUT on the last, wings-level climb target).
pub const RECOVERY_MAX_S: f64 = 5.0;

/// Name of an ArduPlane custom mode ([`crate::runtime::mav::PlaneMode`]).
pub fn plane_mode_name(m: u32) -> &'static str {
    crate::runtime::mav::PlaneMode::from_number(m)
        .map(|p| p.name())
        .unwrap_or("OTHER")
}

/// Options of one companion session.
#[derive(Debug, Clone)]
pub struct Options {
    /// MAVLink connection string (`udpout:127.0.0.1:14555`, `serial:/dev/ttyAMA0:921600`, ...).
    pub connect: String,
    /// The aircraft.
    pub aircraft: AircraftFile,
    /// Settings.
    pub config: CompanionFile,
    /// Directory for the session tlog.
    pub tlog_dir: Option<PathBuf>,
    /// Engage without waiting for `DS_ENABLE` from a ground station.
    pub engage: bool,
    /// MAVLink 2 signing key (32 bytes) and whether unsigned input is accepted.
    pub signing: Option<([u8; 32], bool)>,
    /// Stop after this much wall time (None: until Ctrl-C).
    pub max_wall_s: Option<f64>,
    /// Stop after this much flight time (the autopilot's clock), s.
    pub max_flight_s: Option<f64>,
    /// Warm-start cache (JSON): read at start to seed the first solve, rewritten after
    /// every converged plan. Never flown without a converged re-solve.
    pub plan_cache: Option<PathBuf>,
    /// Print a status line every this many seconds of wall time (None: quiet).
    pub status_every_s: Option<f64>,
}

/// What a session did (also printed at exit).
#[derive(Debug, Clone, Default)]
pub struct Summary {
    /// Flight time observed, s.
    pub flight_s: f64,
    /// Flight time engaged, s.
    pub engaged_s: f64,
    /// Complete cycles flown while engaged.
    pub cycles: u64,
    /// Plans accepted.
    pub plans: u64,
    /// Solves that did not converge.
    pub failed_solves: u64,
    /// Setpoints sent.
    pub setpoints: u64,
    /// Recoveries flown after a disengagement in GUIDED.
    pub recoveries: u64,
    /// Recovery setpoints sent (wings level, pull-out and climb).
    pub recovery_setpoints: u64,
    /// Survey setpoints sent (the wind-profile survey).
    pub survey_setpoints: u64,
    /// Messages received / undecodable.
    pub received: u64,
    /// Values rejected by checks (non-finite, out of range, stale).
    pub rejected_values: u64,
    /// The last [`Summary::EVENTS_KEPT`] events (STATUSTEXT lines), oldest first; a long
    /// flight does not grow it without bound.
    pub events: std::collections::VecDeque<String>,
    /// Events sent in all, including those no longer kept in `events`.
    pub events_total: u64,
    /// Last wind estimate: V_R, p, confidence.
    pub wind: Option<(f64, f64, f64)>,
    /// The wind source and model, the height source and floor margin, the solar input and
    /// the response in use (one line).
    pub sensing: Option<String>,
    /// Average net power of the autopilot's own loiter in the estimated wind (the baseline of
    /// the decision), W.
    pub loiter_w: Option<f64>,
    /// Average net power of the paper's optimal no-wind cycle, W.
    pub no_wind_w: Option<f64>,
    /// Re-plans not flown because they were worse for the same conditions.
    pub kept_plans: u64,
    /// Plan E_sp per cycle of the last plan, J.
    pub plan_e_cycle_j: Option<f64>,
    /// Measured mechanical-equivalent net energy per cycle, mean over the engaged cycles, J.
    pub measured_e_cycle_j: Option<f64>,
    /// Tlog path.
    pub tlog: Option<PathBuf>,
}

impl Summary {
    /// Events kept in [`Summary::events`].
    pub const EVENTS_KEPT: usize = 256;

    /// Record one event, forgetting the oldest beyond [`Summary::EVENTS_KEPT`].
    pub fn push_event(&mut self, text: &str) {
        if self.events.len() >= Self::EVENTS_KEPT {
            self.events.pop_front();
        }
        self.events.push_back(text.to_string());
        self.events_total += 1;
    }
}

/// A live snapshot for progress displays.
#[derive(Debug, Clone, Copy, Default)]
pub struct Snapshot {
    /// DS_STATE.
    pub state: u8,
    /// Flight time, s.
    pub flight_s: f64,
    /// Height, m.
    pub h_m: f64,
    /// Cycles.
    pub cycles: u64,
    /// Battery energy consumed, J (electrical).
    pub consumed_j: f64,
}

/// A line summarising a session.
pub fn format_summary(s: &Summary) -> String {
    let mut out = format!(
        "flight {:.0} s, engaged {:.0} s, {} cycles, {} plans ({} failed solves), {} setpoints, {} messages, {} values rejected",
        s.flight_s, s.engaged_s, s.cycles, s.plans, s.failed_solves, s.setpoints, s.received, s.rejected_values
    );
    if s.recoveries > 0 {
        out.push_str(&format!(
            ", {} recoveries ({} recovery setpoints)",
            s.recoveries, s.recovery_setpoints
        ));
    }
    if let Some((vr, p, c)) = s.wind {
        out.push_str(&format!(
            "\nwind estimate V_R {vr:.2} m/s, p {p:.3}, confidence {c:.2}"
        ));
    }
    if let Some(x) = &s.sensing {
        out.push_str(&format!("\n{x}"));
    }
    if s.survey_setpoints > 0 {
        out.push_str(&format!(
            "\n{} survey setpoints (wind-profile survey)",
            s.survey_setpoints
        ));
    }
    if s.loiter_w.is_some() || s.no_wind_w.is_some() {
        let f = |x: Option<f64>| x.map(|v| format!("{v:.1} W")).unwrap_or("?".into());
        out.push_str(&format!(
            "\nbaseline: autopilot loiter {}, paper no-wind cycle {}",
            f(s.loiter_w),
            f(s.no_wind_w)
        ));
    }
    if s.kept_plans > 0 {
        out.push_str(&format!(
            "\n{} re-plans worse for the same conditions were not flown",
            s.kept_plans
        ));
    }
    if let Some(e) = s.plan_e_cycle_j {
        out.push_str(&format!("\nplanned E_sp per cycle {e:.0} J"));
    }
    if let Some(e) = s.measured_e_cycle_j {
        out.push_str(&format!(", measured {e:.0} J"));
    }
    if let Some(t) = &s.tlog {
        out.push_str(&format!("\ntlog {}", t.display()));
    }
    out
}

#[cfg(test)]
mod summary_tests {
    use super::Summary;

    #[test]
    fn events_are_bounded_and_keep_the_latest() {
        let mut s = Summary::default();
        for i in 0..300 {
            s.push_event(&format!("event {i}"));
        }
        assert_eq!(s.events.len(), Summary::EVENTS_KEPT);
        assert_eq!(s.events_total, 300);
        assert_eq!(s.events.front().map(String::as_str), Some("event 44"));
        assert_eq!(s.events.back().map(String::as_str), Some("event 299"));
    }
}
