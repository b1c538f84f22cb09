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

pub mod estimator;
pub mod params;
pub mod plan;
pub mod planner;
pub mod tap;
pub mod tracker;

use crate::config::aircraft::AircraftFile;
use crate::config::companion::CompanionFile;
use crate::physics::frames::wrap_2pi;
use crate::physics::sun::Sun;
use estimator::{SolarEstimator, WindEstimator, WindEstimatorSettings};
use mavlink::dialects::ardupilotmega as apm;
use mavlink::{AsyncMavConnection, MAVLinkMessageRaw, MavHeader, Message};
use params::Params;
use plan::Plan;
use planner::{PlanOutcome, PlanRequest, Warm};
use std::path::PathBuf;
use std::sync::Arc;
use std::time::{Duration, Instant};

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

/// The companion's state, as `DS_STATE` reports it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DsState {
    /// No autopilot heartbeat (yet, or lost).
    NoLink = 0,
    /// Link up, not allowed to steer (not GUIDED or DS disabled).
    Idle = 1,
    /// Waiting for a valid plan.
    Planning = 2,
    /// The plan says dynamic soaring gains nothing here.
    NoGain = 3,
    /// Plan ready, waiting for the state to enter the envelope / join point.
    Ready = 4,
    /// Streaming setpoints.
    Engaged = 5,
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
    /// Messages received / undecodable.
    pub received: u64,
    /// Values rejected by checks (non-finite, out of range, stale).
    pub rejected_values: u64,
    /// Events (STATUSTEXT lines).
    pub events: Vec<String>,
    /// Last wind estimate: V_R, p, confidence.
    pub wind: Option<(f64, f64, f64)>,
    /// Plan E_sp per cycle of the last plan, J.
    pub plan_e_cycle_j: Option<f64>,
    /// Measured mechanical-equivalent net energy per cycle, mean over the engaged cycles, J.
    pub measured_e_cycle_j: Option<f64>,
    /// Tlog path.
    pub tlog: Option<PathBuf>,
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

/// A decoded incoming frame.
struct Incoming {
    header: MavHeader,
    msg: apm::MavMessage,
    raw: Vec<u8>,
}

#[derive(Debug, Clone, Copy, Default)]
struct VehicleClock {
    boot_s: f64,
    at: Option<Instant>,
    rate: f64,
    anchor: Option<(f64, Instant)>,
}

impl VehicleClock {
    fn update(&mut self, boot_ms: u32, now: Instant) {
        let b = boot_ms as f64 * 1e-3;
        if let Some((b0, w0)) = self.anchor {
            let dw = now.duration_since(w0).as_secs_f64();
            if b < b0 {
                self.anchor = Some((b, now));
            } else if dw >= 0.5 {
                let r = ((b - b0) / dw).clamp(0.05, 2000.0);
                self.rate = if self.rate > 0.0 {
                    0.5 * self.rate + 0.5 * r
                } else {
                    r
                };
                self.anchor = Some((b, now));
            }
        } else {
            self.anchor = Some((b, now));
        }
        self.boot_s = b;
        self.at = Some(now);
    }

    fn rate(&self) -> f64 {
        if self.rate > 0.0 {
            self.rate
        } else {
            1.0
        }
    }

    /// Flight time now (extrapolated), s.
    fn now(&self, now: Instant) -> f64 {
        match self.at {
            Some(at) => self.boot_s + now.duration_since(at).as_secs_f64() * self.rate(),
            None => 0.0,
        }
    }
}

/// What we know about the vehicle.
#[derive(Debug, Clone, Copy, Default)]
struct VehicleState {
    sysid: Option<u8>,
    compid: u8,
    mode: Option<u32>,
    armed: bool,
    last_hb_flight_s: f64,
    last_hb_wall: Option<Instant>,
    link_up: bool,
    // Position / attitude.
    lat_deg: Option<f64>,
    lon_deg: Option<f64>,
    h_m: Option<f64>,
    climb_mps: f64,
    roll_rad: f64,
    pitch_rad: f64,
    yaw_rad: Option<f64>,
    airspeed_mps: Option<f64>,
    unix_offset_s: Option<f64>,
    soc: f64,
    // Battery: integrated electrical energy consumed, J (from V x I), and the raw counter.
    consumed_j: f64,
    energy_consumed_hj: Option<i32>,
    last_batt_flight_s: Option<f64>,
    solar_w: Option<f64>,
}

/// Plan-request bookkeeping.
#[derive(Debug, Clone, Default)]
struct PlannerState {
    busy: bool,
    last_start_flight_s: Option<f64>,
    warm: Option<Warm>,
    warm_no_wind: Option<Warm>,
    no_wind_w: Option<f64>,
    no_wind_i1: f64,
    cycles_at_plan: u64,
    said_weak: bool,
}

/// The companion's synchronous core.
pub struct Companion {
    opts: Options,
    params: Params,
    wind: WindEstimator,
    solar: SolarEstimator,
    v: VehicleState,
    clock: VehicleClock,
    plan: Option<Plan>,
    planner: PlannerState,
    state: DsState,
    phase_s: Option<f64>,
    /// Phase carried over to a new plan (scaled by the periods), for the re-join.
    join_hint_s: Option<f64>,
    /// A re-join that stepped back across the cycle's end: the next wrap is the one already
    /// counted, not a new cycle.
    skip_wrap: bool,
    /// Flight time a recovery started (a disengagement in GUIDED): until it ends the
    /// companion streams the wings-level pull-out and climb of
    /// [`tracker::recovery_setpoint`] instead of going silent on a dive's last target.
    recovery_since_s: Option<f64>,
    last_phase_flight_s: f64,
    cycles: u64,
    cycle_start_consumed_j: Option<f64>,
    engaged_consumed_j0: Option<f64>,
    engaged_cycles0: u64,
    last_e_meas_j: f64,
    engaged_since: Option<f64>,
    engaged_total_s: f64,
    last_sp: Option<tracker::Setpoint>,
    next_hb_s: f64,
    next_tm_s: f64,
    next_rates_s: Option<f64>,
    rates_sent: u32,
    param_queue: std::collections::VecDeque<usize>,
    outbox: Vec<apm::MavMessage>,
    sysid: u8,
    seq_boot_ms: u32,
    summary: Summary,
    sun_cache: Option<(f64, Sun)>,
    weak_msg_flight_s: f64,
    force_replan: bool,
    next_reposition_s: f64,
    started: Instant,
    /// Wall time (us since `started`) of the last frame the reader task received, so a
    /// backlog in the channel is never mistaken for link loss.
    last_rx_us: Arc<std::sync::atomic::AtomicU64>,
}

fn finite(v: f64) -> Option<f64> {
    v.is_finite().then_some(v)
}

impl Companion {
    /// A new core from options; returns warnings from the parameter file.
    pub fn new(opts: Options) -> (Companion, Vec<String>) {
        let cfg = &opts.config;
        let (params, warns) = Params::new(cfg, opts.engage);
        let e = &cfg.estimator;
        let wind = WindEstimator::new(
            WindEstimatorSettings {
                forgetting: e.forgetting,
                prior_weight: e.prior_weight,
                min_log_height_spread: e.min_log_height_spread,
                min_samples: e.min_samples,
                trust_confidence: e.trust_confidence,
            },
            cfg.wind.v_ref_mps,
            cfg.wind.h_ref_m,
            cfg.wind.exponent,
            0.0,
        );
        let solar = SolarEstimator::new(e.solar_forgetting, e.solar_min_model_w);
        let sysid = if cfg.link.system_id == 0 {
            1
        } else {
            cfg.link.system_id
        };
        let mut planner_state = PlannerState::default();
        if let Some(c) = opts.plan_cache.as_deref().and_then(planner::read_cache) {
            planner_state.warm = c.ds.and_then(Warm::from_record);
            planner_state.warm_no_wind = c.no_wind.and_then(Warm::from_record);
        }
        let c = Companion {
            params,
            wind,
            solar,
            v: VehicleState {
                soc: f64::NAN,
                ..Default::default()
            },
            clock: VehicleClock::default(),
            plan: None,
            planner: planner_state,
            state: DsState::NoLink,
            phase_s: None,
            join_hint_s: None,
            skip_wrap: false,
            recovery_since_s: None,
            last_phase_flight_s: 0.0,
            cycles: 0,
            cycle_start_consumed_j: None,
            engaged_consumed_j0: None,
            engaged_cycles0: 0,
            last_e_meas_j: f64::NAN,
            engaged_since: None,
            engaged_total_s: 0.0,
            last_sp: None,
            next_hb_s: 0.0,
            next_tm_s: 0.0,
            next_rates_s: None,
            rates_sent: 0,
            param_queue: Default::default(),
            outbox: Vec::new(),
            sysid,
            seq_boot_ms: 0,
            summary: Summary::default(),
            sun_cache: None,
            weak_msg_flight_s: f64::NEG_INFINITY,
            force_replan: false,
            next_reposition_s: f64::NEG_INFINITY,
            started: Instant::now(),
            last_rx_us: Arc::new(std::sync::atomic::AtomicU64::new(0)),
            opts,
        };
        (c, warns)
    }

    fn compid(&self) -> u8 {
        self.opts.config.link.component_id
    }

    /// The header for our outgoing messages.
    pub fn header(&self) -> MavHeader {
        MavHeader {
            system_id: self.sysid as _,
            component_id: self.compid(),
            sequence: 0,
        }
    }

    /// Flight time now; before the autopilot's clock is known, the wall time since start
    /// (so heartbeats go out and a udpin autopilot learns our address).
    fn flight_now(&self, now: Instant) -> f64 {
        if self.clock.at.is_none() {
            return now.duration_since(self.started).as_secs_f64();
        }
        self.clock.now(now)
    }

    fn status(&mut self, severity: apm::MavSeverity, text: &str) {
        let mut t: String = text.chars().filter(|c| c.is_ascii()).collect();
        t.truncate(50);
        tracing::info!("{text}");
        self.summary.events.push(text.to_string());
        self.outbox
            .push(apm::MavMessage::STATUSTEXT(apm::STATUSTEXT_DATA {
                severity,
                text: t.as_str().into(),
            }));
    }

    fn engaged(&self) -> bool {
        self.state == DsState::Engaged
    }

    fn disengage(&mut self, why: &str, now_s: f64) {
        if !self.engaged() {
            return;
        }
        if let Some(t0) = self.engaged_since.take() {
            self.engaged_total_s += (now_s - t0).max(0.0);
        }
        self.state = DsState::Idle;
        self.phase_s = None;
        self.join_hint_s = None;
        self.skip_wrap = false;
        self.last_sp = None;
        self.status(
            apm::MavSeverity::MAV_SEVERITY_WARNING,
            &format!("DS off: {why}"),
        );
        // Still in GUIDED, the autopilot would hold the last target (perhaps a dive near the
        // ground) for its GUID_TIMEOUT: recover to wings level and a climb first.
        if self.v.link_up && self.v.mode == Some(PLANE_MODE_GUIDED) {
            self.recovery_since_s = Some(now_s);
            self.summary.recoveries += 1;
        }
    }

    /// Stream the recovery attitude while a recovery runs; end it once the aircraft climbs
    /// clear of the floor (no sooner than [`RECOVERY_MIN_S`], no later than
    /// [`RECOVERY_MAX_S`]) or the autopilot leaves GUIDED. Its last target, a wings-level
    /// climb, is what the autopilot holds until its own navigation takes over.
    fn step_recovery(&mut self, now: Instant) {
        let Some(t0) = self.recovery_since_s else {
            return;
        };
        let t = self.flight_now(now);
        let Some(m) = self.measured() else {
            self.recovery_since_s = None;
            return;
        };
        if !self.v.link_up || self.v.mode != Some(PLANE_MODE_GUIDED) {
            self.recovery_since_s = None;
            return;
        }
        let clear = m.climb_mps >= 0.0 && self.clear_of_floor(&m);
        let elapsed = t - t0;
        if (clear && elapsed >= RECOVERY_MIN_S) || elapsed >= RECOVERY_MAX_S || elapsed.is_nan() {
            self.recovery_since_s = None;
            self.status(
                apm::MavSeverity::MAV_SEVERITY_INFO,
                &format!(
                    "DS recovered: h {:.1} m climb {:.1} m/s",
                    m.h_m, m.climb_mps
                ),
            );
            return;
        }
        let (roll, pitch, thrust) = tracker::recovery_setpoint(
            &self.opts.aircraft.aircraft(),
            crate::physics::constants::G_MPS2,
            self.opts.config.tracker.attitude_tau_s,
            &m,
        );
        self.push_attitude_target(roll, pitch, thrust, m.yaw_rad);
        self.summary.recovery_setpoints += 1;
    }

    /// Queue one SET_ATTITUDE_TARGET (quaternion and thrust; body rates ignored).
    fn push_attitude_target(&mut self, roll_rad: f64, pitch_rad: f64, thrust: f64, yaw_rad: f64) {
        let q = tracker::quaternion(roll_rad, pitch_rad, yaw_rad);
        let (ts, tc) = (self.v.sysid.unwrap_or(1), self.v.compid);
        self.outbox
            .push(apm::MavMessage::SET_ATTITUDE_TARGET(apm::SET_ATTITUDE_TARGET_DATA {
                time_boot_ms: self.seq_boot_ms,
                q,
                body_roll_rate: 0.0,
                body_pitch_rate: 0.0,
                body_yaw_rate: 0.0,
                thrust: thrust as f32,
                target_system: ts,
                target_component: tc,
                type_mask: apm::AttitudeTargetTypemask::ATTITUDE_TARGET_TYPEMASK_BODY_ROLL_RATE_IGNORE
                    | apm::AttitudeTargetTypemask::ATTITUDE_TARGET_TYPEMASK_BODY_PITCH_RATE_IGNORE
                    | apm::AttitudeTargetTypemask::ATTITUDE_TARGET_TYPEMASK_BODY_YAW_RATE_IGNORE,
            }));
    }

    /// Handle one decoded message.
    fn on_message(&mut self, header: &MavHeader, msg: &apm::MavMessage, now: Instant) {
        self.summary.received += 1;
        // Learn the autopilot from its heartbeat.
        if let apm::MavMessage::HEARTBEAT(hb) = msg {
            let is_vehicle = hb.autopilot != apm::MavAutopilot::MAV_AUTOPILOT_INVALID
                && !matches!(
                    hb.mavtype,
                    apm::MavType::MAV_TYPE_GCS | apm::MavType::MAV_TYPE_ONBOARD_CONTROLLER
                );
            if is_vehicle {
                match self.v.sysid {
                    None => {
                        self.v.sysid = Some(header.system_id as u8);
                        self.v.compid = header.component_id;
                        if self.opts.config.link.system_id == 0 {
                            self.sysid = header.system_id as u8;
                        }
                    }
                    Some(s)
                        if s as u32 != header.system_id || self.v.compid != header.component_id =>
                    {
                        return;
                    }
                    _ => {}
                }
                self.on_heartbeat(hb, now);
            }
            return;
        }
        // Everything else only from the autopilot (or, for parameters, anyone).
        let from_vehicle = self.v.sysid.map(|s| s as u32) == Some(header.system_id)
            && header.component_id == self.v.compid;
        match msg {
            apm::MavMessage::PARAM_REQUEST_LIST(m)
                if self.for_us(m.target_system, m.target_component) =>
            {
                self.param_queue = (0..self.params.count()).collect();
            }
            apm::MavMessage::PARAM_REQUEST_READ(m)
                if self.for_us(m.target_system, m.target_component) =>
            {
                let idx = if m.param_index >= 0 {
                    Some(m.param_index as usize)
                } else {
                    m.param_id.to_str().ok().and_then(Params::index_of)
                };
                if let Some(i) = idx.filter(|i| *i < self.params.count()) {
                    self.push_param(i);
                }
            }
            apm::MavMessage::PARAM_SET(m) if self.for_us(m.target_system, m.target_component) => {
                let name = m.param_id.to_str().unwrap_or("").to_string();
                if let Some(i) = Params::index_of(&name) {
                    match self.params.set(&name, m.param_value as f64) {
                        Ok(_) => self.on_param_changed(&name, now),
                        Err(e) => self.status(
                            apm::MavSeverity::MAV_SEVERITY_ERROR,
                            &format!("param refused: {e}"),
                        ),
                    }
                    self.push_param(i);
                }
            }
            _ if !from_vehicle => {}
            apm::MavMessage::ATTITUDE(a) => {
                self.clock.update(a.time_boot_ms, now);
                self.seq_boot_ms = a.time_boot_ms;
                let vals = [a.roll, a.pitch, a.yaw].map(|x| finite(x as f64));
                if let [Some(r), Some(p), Some(y)] = vals {
                    if r.abs() <= 3.2 && p.abs() <= 1.6 && y.abs() <= 7.0 {
                        self.v.roll_rad = r;
                        self.v.pitch_rad = p;
                        self.v.yaw_rad = Some(wrap_2pi(y));
                        self.step_control(now);
                        return;
                    }
                }
                self.reject(format_args!("ATTITUDE {} {} {}", a.roll, a.pitch, a.yaw));
            }
            apm::MavMessage::GLOBAL_POSITION_INT(g) => {
                self.clock.update(g.time_boot_ms, now);
                let lat = g.lat as f64 * 1e-7;
                let lon = g.lon as f64 * 1e-7;
                let h = g.relative_alt as f64 * 1e-3;
                if lat.abs() <= 90.0 && lon.abs() <= 180.0 && h.abs() < 20000.0 {
                    self.v.lat_deg = Some(lat);
                    self.v.lon_deg = Some(lon);
                    self.v.h_m = Some(h);
                    self.v.climb_mps = -(g.vz as f64) * 0.01;
                    self.check_height(now);
                } else {
                    self.reject(format_args!(
                        "GLOBAL_POSITION_INT lat {lat} lon {lon} h {h} m"
                    ));
                }
            }
            apm::MavMessage::VFR_HUD(h) => match finite(h.airspeed as f64) {
                Some(a) if (0.0..150.0).contains(&a) => self.v.airspeed_mps = Some(a),
                _ => self.reject(format_args!("VFR_HUD airspeed {}", h.airspeed)),
            },
            apm::MavMessage::SYSTEM_TIME(t) => {
                self.clock.update(t.time_boot_ms, now);
                if t.time_unix_usec > 1_000_000_000_000_000 {
                    self.v.unix_offset_s =
                        Some(t.time_unix_usec as f64 * 1e-6 - t.time_boot_ms as f64 * 1e-3);
                }
            }
            apm::MavMessage::WIND(w) => {
                let h = self.v.h_m.unwrap_or(f64::NAN);
                let from = (w.direction as f64).to_radians();
                if self.wind.add(h, w.speed as f64, from) {
                    self.on_wind_sample(now);
                } else {
                    self.reject(format_args!(
                        "WIND speed {} direction {} at height {h} m",
                        w.speed, w.direction
                    ));
                }
            }
            apm::MavMessage::WIND_COV(w) => {
                let h = self.v.h_m.unwrap_or(f64::NAN);
                if self.wind.add_ned(h, w.wind_x as f64, w.wind_y as f64) {
                    self.on_wind_sample(now);
                } else {
                    self.reject(format_args!(
                        "WIND_COV {} {} at height {h} m",
                        w.wind_x, w.wind_y
                    ));
                }
            }
            apm::MavMessage::BATTERY_STATUS(b) => self.on_battery(b, now),
            _ => {}
        }
    }

    /// Count a refused input value and say which (debug log: `RUST_LOG=dynsoar=debug`).
    fn reject(&mut self, what: std::fmt::Arguments) {
        self.summary.rejected_values += 1;
        tracing::debug!("rejected {what}");
    }

    fn for_us(&self, ts: u8, tc: u8) -> bool {
        (ts == 0 || ts == self.sysid) && (tc == 0 || tc == self.compid())
    }

    fn push_param(&mut self, i: usize) {
        if let Some((d, v)) = self.params.by_index(i) {
            self.outbox
                .push(apm::MavMessage::PARAM_VALUE(apm::PARAM_VALUE_DATA {
                    param_value: v as f32,
                    param_count: self.params.count() as u16,
                    param_index: i as u16,
                    param_id: d.name.into(),
                    param_type: apm::MavParamType::MAV_PARAM_TYPE_REAL32,
                }));
        }
    }

    fn on_param_changed(&mut self, name: &str, now: Instant) {
        let t = self.flight_now(now);
        match name {
            "DS_ENABLE" if self.params.get("DS_ENABLE") < 0.5 => self.disengage("DS_ENABLE=0", t),
            "DS_OBJ" | "DS_HMIN" | "DS_HMARGIN" => {
                // The plan depends on these: re-plan, and fly nothing stale meanwhile.
                self.planner.last_start_flight_s = None;
                self.planner.no_wind_w = None;
                if let Some(p) = self.plan.as_mut() {
                    p.soc = f64::NAN;
                }
                self.force_replan = true;
            }
            _ => {}
        }
    }

    fn on_heartbeat(&mut self, hb: &apm::HEARTBEAT_DATA, now: Instant) {
        let t = self.flight_now(now);
        self.v.last_hb_flight_s = t;
        self.v.last_hb_wall = Some(now);
        let mode = hb.custom_mode;
        let armed = hb
            .base_mode
            .contains(apm::MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED);
        if !self.v.link_up {
            self.v.link_up = true;
            self.state = DsState::Idle;
            self.next_rates_s = Some(t);
            self.rates_sent = 0;
            self.status(
                apm::MavSeverity::MAV_SEVERITY_INFO,
                &format!(
                    "DS companion: autopilot sys {} found",
                    self.v.sysid.unwrap_or(0)
                ),
            );
        }
        if self.v.mode != Some(mode) {
            if self.engaged() && mode != PLANE_MODE_GUIDED {
                self.disengage(&format!("mode {}", plane_mode_name(mode)), t);
            }
            self.v.mode = Some(mode);
        }
        self.v.armed = armed;
    }

    fn on_battery(&mut self, b: &apm::BATTERY_STATUS_DATA, now: Instant) {
        let t = self.flight_now(now);
        let mv = b.voltages[0];
        let volts = if mv != u16::MAX {
            mv as f64 * 1e-3
        } else {
            f64::NAN
        };
        let amps = if b.current_battery != -1 {
            b.current_battery as f64 * 0.01
        } else {
            f64::NAN
        };
        if !(volts.is_finite() && amps.is_finite() && (0.0..1000.0).contains(&volts)) {
            self.reject(format_args!(
                "BATTERY_STATUS id {} {volts} V {amps} A",
                b.id
            ));
            return;
        }
        match b.id {
            0 => {
                let p = volts * amps;
                if let Some(t0) = self.v.last_batt_flight_s {
                    let dt = (t - t0).clamp(0.0, 5.0);
                    self.v.consumed_j += p * dt;
                }
                self.v.last_batt_flight_s = Some(t);
                if b.energy_consumed >= 0 {
                    self.v.energy_consumed_hj = Some(b.energy_consumed);
                }
                if (0..=100).contains(&b.battery_remaining) {
                    self.v.soc = b.battery_remaining as f64 / 100.0;
                }
            }
            1 => {
                let p = (volts * amps).abs();
                self.v.solar_w = Some(p);
                if let (Some(sun), Some(yaw)) = (self.sun_now(now), self.v.yaw_rad) {
                    let model = estimator::panel_model_w(
                        &self.opts.aircraft.aircraft(),
                        &sun,
                        self.v.roll_rad,
                        self.v.pitch_rad,
                        yaw,
                    );
                    self.solar.add(model, p);
                }
            }
            _ => {}
        }
    }

    /// The sun from the ephemeris at the vehicle's position and UTC (cached 10 s).
    fn sun_now(&mut self, now: Instant) -> Option<Sun> {
        let t = self.flight_now(now);
        if let Some((t0, s)) = self.sun_cache {
            if (t - t0).abs() < 10.0 {
                return Some(s);
            }
        }
        let utc = self.v.unix_offset_s? + t;
        let p = crate::physics::ephemeris::sun_position(self.v.lat_deg?, self.v.lon_deg?, utc)?;
        let s = Sun::from_ephemeris(&p);
        self.sun_cache = Some((t, s));
        Some(s)
    }

    fn on_wind_sample(&mut self, now: Instant) {
        // A new wind direction rotates the plan: update the stream at once.
        if self.engaged() {
            self.step_control(now);
        }
    }

    fn check_height(&mut self, now: Instant) {
        if !self.engaged() {
            return;
        }
        let floor = self.floor_m();
        if let Some(h) = self.v.h_m {
            if h < floor {
                let t = self.flight_now(now);
                self.disengage(&format!("height {h:.1} m below {floor:.1} m"), t);
                return;
            }
        }
        // Predictive: a dive that could not be pulled out above the floor any more.
        if let Some(m) = self.measured() {
            if self.pull_out_m(&m) < floor {
                let t = self.flight_now(now);
                self.disengage(
                    &format!(
                        "height {:.1} m at {:.1} m/s down: pull-out below {floor:.1} m",
                        m.h_m, -m.climb_mps
                    ),
                    t,
                );
            }
        }
    }

    /// The steering floor `DS_HMIN + DS_HMARGIN`, m.
    fn floor_m(&self) -> f64 {
        self.params.get("DS_HMIN") + self.params.get("DS_HMARGIN")
    }

    /// Lowest height of a pull-out started now ([`tracker::pull_out_height_m`]), m.
    fn pull_out_m(&self, m: &tracker::Measured) -> f64 {
        tracker::pull_out_height_m(
            &self.opts.aircraft.aircraft(),
            crate::physics::constants::G_MPS2,
            self.opts.config.tracker.attitude_tau_s,
            m,
        )
    }

    /// Height and predicted pull-out both at least [`ENGAGE_MARGIN_M`] above the floor: where
    /// the companion may engage and where a recovery may end.
    fn clear_of_floor(&self, m: &tracker::Measured) -> bool {
        let h = self.floor_m() + ENGAGE_MARGIN_M;
        m.h_m >= h && self.pull_out_m(m) >= h
    }

    fn measured(&self) -> Option<tracker::Measured> {
        Some(tracker::Measured {
            airspeed_mps: self.v.airspeed_mps?,
            yaw_rad: self.v.yaw_rad?,
            h_m: self.v.h_m?,
            climb_mps: self.v.climb_mps,
            roll_rad: self.v.roll_rad,
        })
    }

    fn gains(&self) -> tracker::Gains {
        let t = &self.opts.config.tracker;
        tracker::Gains {
            k_height_per_s2: self.params.get("DS_KH"),
            k_climb_per_s: t.k_climb_per_s,
            lead_s: t.lead_s,
            k_energy_per_s: self.params.get("DS_KE"),
            max_cl_correction: t.max_cl_correction,
            attitude_tau_s: t.attitude_tau_s,
            k_heading_per_s: t.k_heading_per_s,
            phase_slew: t.phase_slew,
            free_roll_cl: t.free_roll_cl,
            rate_window_s: t.rate_window_s,
        }
    }

    /// One more cycle flown: count it, close its energy and mark it (`DS_CYCLE`).
    fn complete_cycle(&mut self) {
        self.cycles += 1;
        self.summary.cycles = self.cycles;
        let e0 = self.cycle_start_consumed_j.replace(self.v.consumed_j);
        if let Some(e0) = e0 {
            let ac = &self.opts.aircraft.solar;
            // Mechanical-equivalent net energy of the cycle (eq. 8's E_sp).
            self.last_e_meas_j = -(self.v.consumed_j - e0) * ac.eta_m * ac.eta_t;
        }
        if self.engaged_consumed_j0.is_none() {
            self.engaged_consumed_j0 = Some(self.v.consumed_j);
            self.engaged_cycles0 = self.cycles;
        }
        self.outbox.push(self.nvf("DS_CYCLE", self.cycles as f64));
    }

    /// Compute and queue one setpoint (engaged only).
    fn step_control(&mut self, now: Instant) {
        if !self.engaged() {
            self.step_recovery(now);
            return;
        }
        let t = self.flight_now(now);
        let (Some(m), Some(plan)) = (self.measured(), self.plan.as_ref()) else {
            self.disengage("no state or plan", t);
            return;
        };
        let from = self.wind.estimate().from_rad;
        let dt = (t - self.last_phase_flight_s).clamp(0.0, 1.0);
        let predicted = self.phase_s.map(|p| p + dt);
        let slew = self.opts.config.tracker.phase_slew;
        let tf = plan.tf_s;
        // On a re-join near the cycle's end the phase may cross it either way: forward is a
        // completed cycle, backward means the next wrap is the one already counted.
        let (ph, rejoin_wraps) = if predicted.is_none() {
            let hint = self.join_hint_s.take();
            let ph = tracker::join_phase(plan, &m, from, hint);
            let w = match (hint, ph) {
                (Some(h), Some(p)) => tracker::rejoin_wraps(h, p, tf),
                _ => 0,
            };
            (ph, w)
        } else {
            let ph = tracker::advance_phase(plan, predicted, dt, m.yaw_rad, from, slew);
            (ph, 0)
        };
        let Some(ph) = ph else {
            self.disengage("heading outside the plan", t);
            return;
        };
        match rejoin_wraps {
            1 => self.complete_cycle(),
            -1 => self.skip_wrap = true,
            _ => {}
        }
        // Cycle wrap: the phase runs forward and jumps back by about t_f.
        if let Some(prev) = self.phase_s {
            if ph + 0.5 * tf < prev {
                if self.skip_wrap {
                    self.skip_wrap = false;
                } else {
                    self.complete_cycle();
                }
            }
        }
        let Some(plan) = self.plan.as_ref() else {
            return;
        };
        let gains = self.gains();
        let ac = self.opts.aircraft.aircraft();
        let sp = tracker::setpoint(
            plan,
            &ac,
            crate::physics::constants::G_MPS2,
            &gains,
            ph,
            from,
            &m,
        );
        self.phase_s = Some(ph);
        self.last_phase_flight_s = t;
        self.last_sp = Some(sp);
        self.push_attitude_target(sp.roll_rad, sp.pitch_rad, sp.thrust, m.yaw_rad);
        self.summary.setpoints += 1;
    }

    fn nvf(&self, name: &str, value: f64) -> apm::MavMessage {
        apm::MavMessage::NAMED_VALUE_FLOAT(apm::NAMED_VALUE_FLOAT_DATA {
            time_boot_ms: self.seq_boot_ms,
            value: value as f32,
            name: name.into(),
        })
    }

    /// Periodic work: heartbeat, link health, rates, telemetry, planning, engagement.
    fn on_tick(&mut self, now: Instant) -> Option<PlanRequest> {
        let t = self.flight_now(now);
        let link = self.opts.config.link.clone();
        if t >= self.next_hb_s || self.next_hb_s - t > 10.0 {
            self.next_hb_s = t + 1.0;
            self.outbox
                .push(apm::MavMessage::HEARTBEAT(apm::HEARTBEAT_DATA {
                    custom_mode: 0,
                    mavtype: apm::MavType::MAV_TYPE_ONBOARD_CONTROLLER,
                    autopilot: apm::MavAutopilot::MAV_AUTOPILOT_INVALID,
                    base_mode: apm::MavModeFlag::empty(),
                    system_status: apm::MavState::MAV_STATE_ACTIVE,
                    mavlink_version: 3,
                }));
        }
        // Link health.
        // Flight time since the last autopilot heartbeat, from the wall clock and the
        // measured clock ratio (robust to the first time_boot_ms arriving after it).
        let since_hb = self
            .v
            .last_hb_wall
            .map(|w| now.duration_since(w).as_secs_f64() * self.clock.rate())
            .unwrap_or(0.0);
        let rx_us = self.last_rx_us.load(std::sync::atomic::Ordering::Relaxed);
        let since_rx = (now.duration_since(self.started).as_micros() as f64 - rx_us as f64)
            * 1e-6
            * self.clock.rate();
        if self.v.link_up
            && since_hb > link.heartbeat_timeout_s
            && since_rx > link.heartbeat_timeout_s
        {
            self.v.link_up = false;
            self.disengage("autopilot heartbeat lost", t);
            self.state = DsState::NoLink;
            self.status(
                apm::MavSeverity::MAV_SEVERITY_WARNING,
                "DS: autopilot link lost",
            );
        }
        // Message rates (twice, in case the first request was lost).
        if let Some(due) = self.next_rates_s {
            if t >= due && self.v.link_up {
                self.request_rates();
                self.rates_sent += 1;
                self.next_rates_s = (self.rates_sent < 2).then_some(t + 2.0);
            }
        }
        // Parameter list, paced.
        for _ in 0..4 {
            match self.param_queue.pop_front() {
                Some(i) => self.push_param(i),
                None => break,
            }
        }
        if t >= self.next_tm_s || self.next_tm_s - t > 10.0 {
            self.next_tm_s = t + 1.0 / link.telemetry_rate_hz;
            self.telemetry(now);
        }
        let req = self.maybe_plan(now);
        self.maybe_engage(now);
        req
    }

    fn request_rates(&mut self) {
        let l = &self.opts.config.link;
        let (ts, tc) = (self.v.sysid.unwrap_or(1), self.v.compid);
        let list = [
            (30u32, l.state_rate_hz),
            (33, l.state_rate_hz),
            (74, l.state_rate_hz),
            (168, l.wind_rate_hz),
            (147, l.battery_rate_hz),
            (2, l.battery_rate_hz),
        ];
        for (id, hz) in list {
            self.outbox
                .push(apm::MavMessage::COMMAND_LONG(apm::COMMAND_LONG_DATA {
                    param1: id as f32,
                    param2: (1e6 / hz) as f32,
                    command: apm::MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL,
                    target_system: ts,
                    target_component: tc,
                    ..apm::COMMAND_LONG_DATA::DEFAULT
                }));
        }
    }

    fn telemetry(&mut self, now: Instant) {
        let w = self.wind.estimate();
        let (att, _) = self.solar.factor();
        let mut vals: Vec<(&str, f64)> = vec![
            ("DS_STATE", self.state as u8 as f64),
            ("DS_VR", w.v_ref_mps),
            ("DS_P", w.exponent),
            ("DS_WDIR", w.from_rad.to_degrees()),
            ("DS_WCONF", w.confidence),
            ("DS_ATTEN", att),
            ("DS_CYCLES", self.cycles as f64),
        ];
        if let Some(p) = &self.plan {
            let tf = p.tf_s;
            vals.extend([
                ("DS_E_CYC", p.energy.sp_j()),
                ("DS_P_NET", p.avg_net_power_w),
                ("DS_P_WIND", p.energy.wind_j / tf),
                ("DS_P_SUN", p.energy.sun_j / tf),
                ("DS_TF", tf),
                ("DS_SOLVMS", p.solve_ms),
            ]);
            if let Some(g) = p.gain_w() {
                vals.push(("DS_GAIN", g));
            }
        }
        if self.last_e_meas_j.is_finite() {
            vals.push(("DS_E_MEAS", self.last_e_meas_j));
        }
        if let Some(sp) = &self.last_sp {
            vals.push(("DS_PHASE", sp.phase_s));
            vals.push(("DS_EH", sp.e_h_m));
        }
        let _ = now;
        for (n, v) in vals {
            let m = self.nvf(n, v);
            self.outbox.push(m);
        }
    }

    fn wind_ok(&self) -> Result<(), String> {
        let w = self.wind.estimate();
        let wmin = self.params.get("DS_WMIN");
        let wmax = self.opts.config.envelope.wind_max_mps;
        if w.v_ref_mps < wmin {
            Err(format!("wind {:.1} m/s < DS_WMIN {wmin:.1}", w.v_ref_mps))
        } else if w.v_ref_mps > wmax {
            Err(format!("wind {:.1} m/s > {wmax:.1}", w.v_ref_mps))
        } else {
            Ok(())
        }
    }

    fn maybe_plan(&mut self, now: Instant) -> Option<PlanRequest> {
        if self.planner.busy || !self.v.link_up {
            return None;
        }
        let t = self.flight_now(now);
        let (acc, _) = self.wind.counts();
        if acc < 10 {
            return None;
        }
        let sun = self.sun_now(now)?;
        if let Err(why) = self.wind_ok() {
            // DS gains nothing in (almost) still air: say so, do not plan or fly.
            if self.plan.is_some() || !self.planner.said_weak || t - self.weak_msg_flight_s > 30.0 {
                self.plan = None;
                self.disengage(&why, t);
                self.state = DsState::NoGain;
                self.planner.said_weak = true;
                self.weak_msg_flight_s = t;
                self.status(
                    apm::MavSeverity::MAV_SEVERITY_NOTICE,
                    &format!("DS gains nothing: {why}"),
                );
            }
            return None;
        }
        self.planner.said_weak = false;
        let w = self.wind.estimate();
        let (att, _) = self.solar.factor();
        let i1 = planner::i1_w(&self.opts.aircraft, &sun, att);
        let p = &self.opts.config.planner;
        let interval_ok = self
            .planner
            .last_start_flight_s
            .map(|s| t - s >= p.min_interval_s)
            .unwrap_or(true);
        if !interval_ok {
            return None;
        }
        let why = match &self.plan {
            None => Some("first plan".to_string()),
            Some(_) if self.force_replan => Some("settings changed".to_string()),
            Some(pl) => {
                let (vr0, p0) = match pl.wind.profile {
                    crate::physics::wind::WindProfile::PowerLaw {
                        v_ref_mps,
                        exponent,
                        ..
                    } => (v_ref_mps, exponent),
                    _ => (0.0, 0.0),
                };
                if (w.v_ref_mps - vr0).abs() > self.params.get("DS_RP_VR") {
                    Some(format!("V_R {vr0:.2} -> {:.2}", w.v_ref_mps))
                } else if (w.exponent - p0).abs() > self.params.get("DS_RP_P") {
                    Some(format!("p {p0:.3} -> {:.3}", w.exponent))
                } else if (i1 - pl.i1_w).abs() > self.params.get("DS_RP_SUN") * pl.i1_w.max(5.0) {
                    Some(format!("I1 {:.0} -> {i1:.0} W", pl.i1_w))
                } else if pl.soc.is_finite()
                    && self.v.soc.is_finite()
                    && (self.v.soc - pl.soc).abs() > self.params.get("DS_RP_SOC")
                {
                    Some("battery".to_string())
                } else if (self.cycles - self.planner.cycles_at_plan) as f64
                    >= self.params.get("DS_RP_CYC")
                {
                    Some("periodic".to_string())
                } else {
                    None
                }
            }
        };
        let why = why?;
        self.force_replan = false;
        let with_no_wind = self.planner.no_wind_w.is_none()
            || (i1 - self.planner.no_wind_i1).abs()
                > self.params.get("DS_RP_SUN") * self.planner.no_wind_i1.max(5.0);
        self.planner.busy = true;
        self.planner.last_start_flight_s = Some(t);
        self.planner.cycles_at_plan = self.cycles;
        if self.plan.is_none() && self.state != DsState::NoGain {
            self.state = DsState::Planning;
        }
        tracing::info!("re-plan: {why}");
        let env = &self.opts.config.envelope;
        Some(PlanRequest {
            aircraft: self.opts.aircraft.clone(),
            wind: w.field(),
            sun,
            attenuation: att,
            h_clearance_m: self.params.get("DS_HMIN")
                + self.params.get("DS_HMARGIN")
                + env.plan_clearance_m,
            nodes: p.nodes,
            control_rate_weight_w: p.control_rate_weight_w,
            objective: self.params.get("DS_OBJ") as u8,
            max_iter: p.max_iter,
            deadline: Instant::now() + Duration::from_secs_f64(p.deadline_s),
            with_no_wind,
            soc: self.v.soc,
            warm: self.planner.warm.clone(),
            warm_no_wind: self.planner.warm_no_wind.clone(),
        })
    }

    fn on_plan(&mut self, out: PlanOutcome, now: Instant) {
        self.planner.busy = false;
        let t = self.flight_now(now);
        if let Some(nw) = out.no_wind_power_w {
            self.planner.no_wind_w = Some(nw);
        }
        if out.warm_no_wind.is_some() {
            self.planner.warm_no_wind = out.warm_no_wind.clone();
        }
        match out.plan {
            Some(mut p) if p.is_valid() => {
                self.planner.no_wind_i1 = p.i1_w;
                if p.no_wind_power_w.is_none() {
                    p.no_wind_power_w = self.planner.no_wind_w;
                }
                self.planner.warm = out.warm;
                self.save_cache();
                self.summary.plans += 1;
                self.summary.plan_e_cycle_j = Some(p.energy.sp_j());
                let gain = p.gain_w();
                self.status(
                    apm::MavSeverity::MAV_SEVERITY_INFO,
                    &format!(
                        "plan {:.1}W gain {}W tf {:.1}s {:.0}ms",
                        p.avg_net_power_w,
                        gain.map(|g| format!("{g:.1}")).unwrap_or("?".into()),
                        p.tf_s,
                        out.solve_ms
                    ),
                );
                let min_gain = self.params.get("DS_GAINMIN");
                let replacing = self.plan.is_some();
                if gain.map(|g| g < min_gain).unwrap_or(true) {
                    self.disengage("DS gains nothing", t);
                    self.plan = None;
                    self.state = DsState::NoGain;
                    self.status(
                        apm::MavSeverity::MAV_SEVERITY_NOTICE,
                        &format!(
                            "DS gains nothing: {} W < {min_gain:.1} W",
                            gain.map(|g| format!("{g:.1}")).unwrap_or("?".into())
                        ),
                    );
                    return;
                }
                let old_tf = self.plan.as_ref().map(|q| q.tf_s);
                let new_tf = p.tf_s;
                self.plan = Some(p);
                if self.engaged() {
                    // Re-join the new plan at the heading-matched phase nearest to where the
                    // old one was (plans warm-started from each other are alike).
                    self.join_hint_s = match (self.phase_s, old_tf) {
                        (Some(ph), Some(tf)) if tf > 0.0 => Some(ph * new_tf / tf),
                        _ => None,
                    };
                    self.phase_s = None;
                } else {
                    self.state = DsState::Ready;
                }
                let _ = replacing;
            }
            _ => {
                self.summary.failed_solves += 1;
                let keep = if self.plan.is_some() {
                    "keeping last plan"
                } else {
                    "no plan"
                };
                self.status(
                    apm::MavSeverity::MAV_SEVERITY_WARNING,
                    &format!("re-plan failed: {}; {keep}", out.message),
                );
                if self.plan.is_none() {
                    self.disengage("no valid plan", t);
                }
            }
        }
    }

    /// Persist the warm starts (the last converged DS and no-wind cycles).
    fn save_cache(&self) {
        let Some(path) = &self.opts.plan_cache else {
            return;
        };
        let c = planner::WarmCache {
            ds: self.planner.warm.as_ref().map(|w| w.record()),
            no_wind: self.planner.warm_no_wind.as_ref().map(|w| w.record()),
        };
        if let Err(e) = planner::write_cache(path, &c) {
            tracing::warn!("cannot write plan cache {}: {e}", path.display());
        }
    }

    fn maybe_engage(&mut self, now: Instant) {
        let t = self.flight_now(now);
        let allowed = self.v.link_up
            && self.v.mode == Some(PLANE_MODE_GUIDED)
            && self.params.get("DS_ENABLE") >= 0.5;
        if self.engaged() {
            if !allowed {
                self.disengage("not allowed", t);
            } else if self.plan.is_none() {
                self.disengage("no valid plan", t);
            }
            return;
        }
        if matches!(self.state, DsState::NoGain | DsState::NoLink) {
            return;
        }
        if !allowed {
            self.state = DsState::Idle;
            if self.plan.is_some() {
                self.state = DsState::Ready;
            }
            return;
        }
        let (Some(plan), Some(m)) = (self.plan.as_ref(), self.measured()) else {
            self.state = DsState::Planning;
            return;
        };
        self.state = DsState::Ready;
        if self.recovery_since_s.is_some() {
            return;
        }
        let env = &self.opts.config.envelope;
        // The margin on the predicted pull-out too, so a join is not undone by the height
        // guard's next check (engage, disengage, engage within milliseconds).
        if !self.clear_of_floor(&m)
            || m.airspeed_mps < env.v_min_mps
            || m.airspeed_mps > env.v_max_mps
        {
            return;
        }
        if self.wind_ok().is_err() {
            return;
        }
        let from = self.wind.estimate().from_rad;
        let Some(ph) = tracker::join_phase(plan, &m, from, None) else {
            return;
        };
        let (xs, _) = plan.sample(ph);
        if (xs.h_m - m.h_m).abs() > env.join_height_m
            || (xs.v_mps - m.airspeed_mps).abs() > env.join_speed_mps
        {
            self.approach(now);
            return;
        }
        self.state = DsState::Engaged;
        self.engaged_since = Some(t);
        self.phase_s = None;
        self.cycle_start_consumed_j = None;
        self.status(
            apm::MavSeverity::MAV_SEVERITY_NOTICE,
            &format!(
                "DS engaged at phase {:.1}/{:.1}s h {:.1}m",
                ph, plan.tf_s, m.h_m
            ),
        );
        self.step_control(now);
    }

    /// Bring the autopilot's guided loiter to the plan's join height and loop size
    /// (`MAV_CMD_DO_REPOSITION` with the current position, the join height, the plan's
    /// radius and turn direction), at most every 10 s of flight time.
    fn approach(&mut self, now: Instant) {
        let t = self.flight_now(now);
        if t < self.next_reposition_s {
            return;
        }
        let (Some(plan), Some(lat), Some(lon)) =
            (self.plan.as_ref(), self.v.lat_deg, self.v.lon_deg)
        else {
            return;
        };
        let n = plan.states.len() as f64;
        let h_mean = plan.states.iter().map(|x| x.h_m).sum::<f64>() / n;
        let v_mean = plan.states.iter().map(|x| x.v_mps).sum::<f64>() / n;
        let h_join = h_mean.max(self.floor_m() + 3.0);
        let radius = (v_mean * plan.tf_s / std::f64::consts::TAU).clamp(10.0, 500.0);
        // psi increasing is clockwise seen from above; DO_REPOSITION param4 != 0 is CCW.
        let ccw = if plan.turn_sign >= 0.0 { 0.0 } else { 1.0 };
        self.next_reposition_s = t + 10.0;
        let (ts, tc) = (self.v.sysid.unwrap_or(1), self.v.compid);
        self.outbox
            .push(apm::MavMessage::COMMAND_INT(apm::COMMAND_INT_DATA {
                param1: -1.0,
                param2: 0.0,
                param3: radius as f32,
                param4: ccw,
                x: (lat * 1e7) as i32,
                y: (lon * 1e7) as i32,
                z: h_join as f32,
                command: apm::MavCmd::MAV_CMD_DO_REPOSITION,
                target_system: ts,
                target_component: tc,
                frame: apm::MavFrame::MAV_FRAME_GLOBAL_RELATIVE_ALT,
                current: 0,
                autocontinue: 0,
            }));
        tracing::info!("approach: guided loiter at {h_join:.1} m, radius {radius:.0} m");
    }

    fn snapshot(&self, now: Instant) -> Snapshot {
        Snapshot {
            state: self.state as u8,
            flight_s: self.flight_now(now),
            h_m: self.v.h_m.unwrap_or(f64::NAN),
            cycles: self.cycles,
            consumed_j: self.v.consumed_j,
        }
    }

    fn finish(mut self, now: Instant) -> Summary {
        let t = self.flight_now(now);
        if let Some(t0) = self.engaged_since.take() {
            self.engaged_total_s += (t - t0).max(0.0);
        }
        let mut s = std::mem::take(&mut self.summary);
        s.flight_s = t;
        s.engaged_s = self.engaged_total_s;
        let w = self.wind.estimate();
        s.wind = Some((w.v_ref_mps, w.exponent, w.confidence));
        if let (Some(e0), Some(e1)) = (self.engaged_consumed_j0, self.cycle_start_consumed_j) {
            let n = self.cycles.saturating_sub(self.engaged_cycles0);
            if n > 0 {
                let sc = &self.opts.aircraft.solar;
                s.measured_e_cycle_j = Some(-(e1 - e0) * sc.eta_m * sc.eta_t / n as f64);
            }
        }
        s
    }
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

fn raw_bytes(raw: &MAVLinkMessageRaw) -> Vec<u8> {
    match raw {
        MAVLinkMessageRaw::V1(m) => m.raw_bytes().to_vec(),
        MAVLinkMessageRaw::V2(m) => m.raw_bytes().to_vec(),
    }
}

/// Send (and log) everything the core queued.
async fn send_outbox(
    core: &mut Companion,
    conn: &mavlink::AsyncDialectConnection<mavlink::static_dialect::StaticDialect<apm::MavMessage>>,
    tlog: &mut Option<(crate::runtime::tlog::TlogWriter, PathBuf)>,
) {
    let header = core.header();
    for msg in core.outbox.drain(..) {
        if let Some((w, _)) = tlog.as_mut() {
            let mut raw = mavlink::MAVLinkV2MessageRaw::new();
            raw.serialize_message(header, &msg);
            let _ = w.write_frame_now(raw.raw_bytes());
        }
        if let Err(e) = conn.send(&header, &msg).await {
            tracing::debug!("send {}: {e}", msg.message_name());
        }
    }
}

/// Run one companion session until Ctrl-C, `max_wall_s`, or an unrecoverable link error.
pub async fn run(
    opts: Options,
    progress: Option<tokio::sync::watch::Sender<Snapshot>>,
) -> anyhow::Result<Summary> {
    use anyhow::Context;
    let mut conn = mavlink::connect_async::<apm::MavMessage>(&opts.connect)
        .await
        .with_context(|| format!("cannot open MAVLink connection `{}`", opts.connect))?;
    if let Some((key, allow_unsigned)) = opts.signing {
        conn.setup_signing(Some(mavlink::SigningConfig::new(
            key,
            0,
            true,
            allow_unsigned,
        )));
    }
    let conn = Arc::new(conn);
    let mut tlog = match &opts.tlog_dir {
        Some(dir) => {
            let name = format!(
                "companion-{}.tlog",
                chrono::Utc::now().format("%Y%m%dT%H%M%S%.3fZ")
            );
            let p = dir.join(name);
            Some((
                crate::runtime::tlog::TlogWriter::create(&p)
                    .with_context(|| format!("cannot create tlog {}", p.display()))?,
                p,
            ))
        }
        None => None,
    };
    let (tx, mut rx) = tokio::sync::mpsc::channel::<Incoming>(4096);
    let reader_conn = conn.clone();
    let (mut core, warns) = Companion::new(opts.clone());
    let last_rx = core.last_rx_us.clone();
    let t_start = core.started;
    let reader = tokio::spawn(async move {
        loop {
            match reader_conn.recv_raw().await {
                Ok(raw) => {
                    last_rx.store(
                        t_start.elapsed().as_micros() as u64,
                        std::sync::atomic::Ordering::Relaxed,
                    );
                    let bytes = raw_bytes(&raw);
                    let header = MavHeader {
                        system_id: raw.system_id() as _,
                        component_id: raw.component_id(),
                        sequence: raw.sequence(),
                    };
                    // Unknown ids and malformed payloads are dropped here.
                    let Ok(msg) =
                        apm::MavMessage::parse(raw.version(), raw.message_id(), raw.payload())
                    else {
                        continue;
                    };
                    if tx
                        .send(Incoming {
                            header,
                            msg,
                            raw: bytes,
                        })
                        .await
                        .is_err()
                    {
                        break;
                    }
                }
                Err(mavlink::error::MessageReadError::Io(e))
                    if e.kind() == std::io::ErrorKind::UnexpectedEof =>
                {
                    // TCP peer closed or serial gone: retry slowly; link loss is detected
                    // by the heartbeat timeout.
                    tokio::time::sleep(Duration::from_millis(200)).await;
                }
                Err(_) => tokio::time::sleep(Duration::from_millis(5)).await,
            }
        }
    });
    for w in warns {
        tracing::warn!("{w}");
        eprintln!("warning: {w}");
    }
    let (plan_tx, mut plan_rx) = tokio::sync::mpsc::channel::<PlanOutcome>(4);
    let start = Instant::now();
    let mut tick = tokio::time::interval(Duration::from_millis(5));
    tick.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Skip);
    let mut next_status = start;
    let stop_at = opts.max_wall_s.map(|s| start + Duration::from_secs_f64(s));
    let ctrl_c = tokio::signal::ctrl_c();
    tokio::pin!(ctrl_c);
    loop {
        let mut plan_req = None;
        tokio::select! {
            inc = rx.recv() => {
                let Some(inc) = inc else { break };
                if let Some((w, _)) = tlog.as_mut() {
                    let _ = w.write_frame_now(&inc.raw);
                }
                core.on_message(&inc.header, &inc.msg, Instant::now());
            }
            out = plan_rx.recv() => {
                if let Some(out) = out {
                    core.on_plan(out, Instant::now());
                }
            }
            _ = tick.tick() => {
                let now = Instant::now();
                plan_req = core.on_tick(now);
                if let Some(p) = &progress {
                    let _ = p.send(core.snapshot(now));
                }
                if let Some(every) = opts.status_every_s {
                    if now >= next_status {
                        next_status = now + Duration::from_secs_f64(every);
                        let s = core.snapshot(now);
                        eprintln!(
                            "[{:7.1} s] state {} h {:6.1} m cycles {} consumed {:.0} J",
                            s.flight_s, s.state, s.h_m, s.cycles, s.consumed_j
                        );
                    }
                }
                let flight_done = opts
                    .max_flight_s
                    .map(|m| core.v.link_up && core.flight_now(now) >= m)
                    .unwrap_or(false);
                if flight_done || stop_at.map(|s| now >= s).unwrap_or(false) {
                    break;
                }
            }
            _ = &mut ctrl_c => break,
        }
        if let Some(req) = plan_req {
            let tx = plan_tx.clone();
            tokio::task::spawn_blocking(move || {
                let out = planner::solve(req);
                let _ = tx.blocking_send(out);
            });
        }
        send_outbox(&mut core, &conn, &mut tlog).await;
    }
    // Stopping while engaged in GUIDED: the autopilot would hold the last cycle target for
    // its GUID_TIMEOUT, so leave it a wings-level climb instead.
    if core.engaged() {
        let now = Instant::now();
        let t = core.flight_now(now);
        core.disengage("companion stopping", t);
        core.step_recovery(now);
        send_outbox(&mut core, &conn, &mut tlog).await;
    }
    reader.abort();
    let mut summary = core.finish(Instant::now());
    if let Some((mut w, p)) = tlog {
        let _ = w.flush();
        summary.tlog = Some(p);
    }
    Ok(summary)
}
