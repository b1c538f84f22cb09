//! The companion's synchronous core: messages, clock ticks and plan outcomes in, queued
//! messages out. It never reads a clock: every entry point takes the wall time `now` as an
//! argument, and flight time is derived from the autopilot's `time_boot_ms`.

use super::engagement::{self, permission, Engagement, Recovery, Tracking, Wait};
use super::estimator::{self, SolarEstimator};
use super::height::{self, HeightSettings};
use super::limits::{AutopilotLimits, Envelope, Limit, DEFAULT_LOITER_RADIUS_M};
use super::output::{self, Target};
use super::params::{Param, Params};
use super::plan::Plan;
use super::planner::{self, PlanOutcome, PlanRequest, Warm};
use super::policy::{self, Conditions, PlanDecision, ReplanReason, Thresholds};
use super::profile_fit::{self, FittedModel, WindEstimator, WindEstimatorSettings};
use super::response::AttitudeLimits;
use super::sensing::{FitSample, Sensing, SolarSource};
use super::survey;
use super::tracker;
use super::vehicle::{Input, Stream, VehicleClock, VehicleState};
use super::{
    plane_mode_name, Options, Snapshot, Summary, ENGAGE_MARGIN_M, PLANE_MODE_GUIDED,
    RECOVERY_MAX_S, RECOVERY_MIN_S,
};
use crate::physics::loiter::{loiter_power, Loiter, LoiterPower};
use crate::physics::sun::Sun;
use mavlink::dialects::ardupilotmega as apm;
use mavlink::MavHeader;
use std::time::{Duration, Instant};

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
    /// The last plan (or the wind) says dynamic soaring gains nothing: why. Cleared by a plan
    /// that gains, or a new link.
    no_gain: Option<String>,
    /// Why the running solve was requested.
    pending_reason: Option<ReplanReason>,
    /// The loiter baseline in the conditions of the running solve.
    pending_loiter: Option<LoiterPower>,
    /// The loiter baseline of the held plan.
    held_loiter: Option<LoiterPower>,
    /// The floor margin the running solve was requested with, m.
    pending_margin_m: Option<f64>,
    /// The pull-out lift the running solve was requested with, m.
    pending_lift_m: Option<f64>,
    /// The running solve is a full search ([`policy::full_search_due`]).
    pending_full: bool,
    /// Flight time of the last full search's request, s.
    last_full_flight_s: Option<f64>,
    /// A warm re-plan judged that DS gains nothing: the next request is a full search that
    /// checks it ([`policy::recheck_no_gain`]).
    recheck: bool,
}

/// The companion's synchronous core.
pub struct Companion {
    opts: Options,
    params: Params,
    wind: WindEstimator,
    solar: SolarEstimator,
    /// The companion's own measurements: wind triangle, height, response, solar source.
    sensing: Sensing,
    /// The profile survey being flown (with [`Engagement::Survey`]).
    survey: Option<survey::Survey>,
    /// A survey was flown (done or stopped) since the fit last identified the profile: not
    /// again until it has.
    survey_tried: bool,
    /// The floor margin of the plan held (its wingtip clearance was made for it), m.
    plan_margin_m: Option<f64>,
    /// The planning lift after stops by the pull-out guard and the flight time it was set,
    /// (m, s) ([`policy::lift_after_pull_out_stop`]).
    pull_out_lift: (f64, f64),
    /// The pull-out lift the plan held was made with, m.
    plan_lift_m: f64,
    /// Flight time of the latest input or tick, s.
    t_s: f64,
    /// `time_boot_ms` of the last ATTITUDE the measurements took.
    last_attitude_boot_ms: Option<u32>,
    v: VehicleState,
    clock: VehicleClock,
    plan: Option<Plan>,
    planner: PlannerState,
    eng: Engagement,
    cycles: u64,
    cycle_start_consumed_j: Option<f64>,
    engaged_consumed_j0: Option<f64>,
    engaged_cycles0: u64,
    last_e_meas_j: f64,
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
    limits: AutopilotLimits,
    envelope: Envelope,
    /// The envelope last announced (STATUSTEXT and log).
    announced: Option<Envelope>,
    /// The last refusal to engage announced, and when.
    refused: Option<(String, f64)>,
    /// Flight time the link came up, s.
    link_since_s: f64,
    /// Height and airspeed of the autopilot's own flight (last seen while not steering), the
    /// airspeed true.
    loiter_seen: Option<(f64, f64)>,
    /// Preflight only: run the checks, never plan or steer.
    preflight: bool,
}

/// A stream below this fraction of its requested rate is "far below" it: no engagement.
pub const MIN_RATE_FRACTION: f64 = 0.5;

/// Interval between requests for autopilot limits still missing, s of flight time.
pub const LIMITS_RETRY_S: f64 = 2.0;

/// One preflight check: what the companion needs before it engages.
#[derive(Debug, Clone, PartialEq)]
pub struct Check {
    /// What is checked.
    pub name: String,
    /// Passed.
    pub pass: bool,
    /// Needed to engage (a failed optional check is only reported).
    pub required: bool,
    /// The value seen or why it failed.
    pub detail: String,
}

impl Companion {
    /// A new core from options, started at wall time `now`; returns warnings from the
    /// parameter file.
    pub fn new(opts: Options, now: Instant) -> (Companion, Vec<String>) {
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
        let hf = &cfg.height;
        let sensing = Sensing::new(
            HeightSettings {
                source: hf.source,
                baro_sigma_m: hf.baro_sigma_m,
                gps_sigma_m: hf.gps_sigma_m,
                k_sigma: hf.k_sigma,
                ..Default::default()
            },
            cfg.tracker.attitude_tau_s,
        );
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
        let limits = AutopilotLimits::default();
        let envelope = Envelope::new(&limits, &opts.aircraft, &cfg.envelope);
        let c = Companion {
            limits,
            envelope,
            announced: None,
            refused: None,
            link_since_s: 0.0,
            loiter_seen: None,
            preflight: false,
            params,
            wind,
            solar,
            sensing,
            survey: None,
            survey_tried: false,
            plan_margin_m: None,
            pull_out_lift: (0.0, 0.0),
            plan_lift_m: 0.0,
            t_s: 0.0,
            last_attitude_boot_ms: None,
            v: VehicleState::new(),
            clock: VehicleClock::default(),
            plan: None,
            planner: planner_state,
            eng: Engagement::NoLink,
            cycles: 0,
            cycle_start_consumed_j: None,
            engaged_consumed_j0: None,
            engaged_cycles0: 0,
            last_e_meas_j: f64::NAN,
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
            started: now,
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

    /// Wall time the core was started.
    pub fn started(&self) -> Instant {
        self.started
    }

    /// The engagement state.
    pub fn engagement(&self) -> &Engagement {
        &self.eng
    }

    /// The plan being flown or ready.
    pub fn plan(&self) -> Option<&Plan> {
        self.plan.as_ref()
    }

    /// The parameters.
    pub fn params(&self) -> &Params {
        &self.params
    }

    /// Preflight only (`dynsoar companion --check`): checks run, nothing is planned or
    /// steered.
    pub fn set_preflight(&mut self) {
        self.preflight = true;
    }

    /// The link is up, the stream rates had time to be measured, and every required check
    /// passes.
    pub fn preflight_settled(&self, now: Instant) -> bool {
        let t = self.flight_now(now);
        self.v.link_up
            && t - self.link_since_s >= 3.0 * super::vehicle::RATE_WINDOW_S
            && self.checks(now).iter().all(|c| c.pass || !c.required)
    }

    /// The envelope the planner and the tracker use now.
    pub fn envelope(&self) -> &Envelope {
        &self.envelope
    }

    /// The autopilot's limits read so far.
    pub fn limits(&self) -> &AutopilotLimits {
        &self.limits
    }

    /// The wind-profile estimate now.
    pub fn wind_estimate(&self) -> profile_fit::WindEstimate {
        self.wind.estimate()
    }

    /// The vehicle state.
    pub fn vehicle(&self) -> &VehicleState {
        &self.v
    }

    /// The session's counters so far.
    pub fn summary(&self) -> &Summary {
        &self.summary
    }

    /// Everything queued for sending since the last call.
    pub fn take_outbox(&mut self) -> Vec<apm::MavMessage> {
        std::mem::take(&mut self.outbox)
    }

    /// Steering the cycle?
    pub fn engaged(&self) -> bool {
        self.eng.engaged()
    }

    /// A line naming the state and what it waits for.
    pub fn describe(&self) -> String {
        self.eng.describe(self.plan.is_some())
    }

    /// Flight time now; before the autopilot's clock is known, the wall time since start
    /// (so heartbeats go out and a udpin autopilot learns our address).
    pub fn flight_now(&self, now: Instant) -> f64 {
        if !self.clock.known() {
            return now.saturating_duration_since(self.started).as_secs_f64();
        }
        self.clock.now(now)
    }

    fn target(&self) -> Target {
        Target {
            system: self.v.sysid.unwrap_or(1),
            component: self.v.compid,
        }
    }

    fn status(&mut self, severity: apm::MavSeverity, text: &str) {
        tracing::info!("{text}");
        self.summary.push_event(text);
        self.outbox.push(output::statustext(severity, text));
    }

    /// Stop steering the cycle (no-op unless engaged). Still in GUIDED, the autopilot would
    /// hold the last target (perhaps a dive near the ground) for its GUID_TIMEOUT: a recovery
    /// to wings level and a climb follows.
    pub fn disengage(&mut self, why: &str, now_s: f64) {
        let Engagement::Engaged(tr) = &self.eng else {
            return;
        };
        self.engaged_total_s += (now_s - tr.since_s).max(0.0);
        self.last_sp = None;
        self.status(
            apm::MavSeverity::MAV_SEVERITY_WARNING,
            &format!("DS off: {why}"),
        );
        if self.v.link_up && self.v.mode == Some(PLANE_MODE_GUIDED) {
            self.eng = Engagement::Recovering(Recovery { since_s: now_s });
            self.summary.recoveries += 1;
        } else {
            self.eng = Engagement::Standby(Wait::Start);
        }
    }

    /// Stream the recovery attitude while a recovery runs; end it once the aircraft climbs
    /// clear of the floor (no sooner than [`RECOVERY_MIN_S`], no later than
    /// [`RECOVERY_MAX_S`]) or the autopilot leaves GUIDED. Its last target, a wings-level
    /// climb, is what the autopilot holds until its own navigation takes over.
    pub fn step_recovery(&mut self, now: Instant) {
        let Engagement::Recovering(r) = self.eng else {
            return;
        };
        let t = self.flight_now(now);
        let Some(m) = self.v.measured() else {
            self.eng = Engagement::Standby(Wait::Start);
            return;
        };
        if !self.v.link_up || self.v.mode != Some(PLANE_MODE_GUIDED) {
            self.eng = Engagement::Standby(Wait::Start);
            return;
        }
        let clear = m.climb_mps >= 0.0 && self.clear_of_floor(&m);
        let elapsed = t - r.since_s;
        if (clear && elapsed >= RECOVERY_MIN_S) || elapsed >= RECOVERY_MAX_S || elapsed.is_nan() {
            self.eng = Engagement::Standby(Wait::Start);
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
        let (roll, pitch, thrust) = self.envelope.clip(roll, pitch, thrust);
        self.push_attitude_target(t, roll, pitch, thrust, m.yaw_rad);
        self.summary.recovery_setpoints += 1;
    }

    /// Queue one attitude target sent at flight time `t_s` (the response identification
    /// learns from what was asked for).
    fn push_attitude_target(
        &mut self,
        t_s: f64,
        roll_rad: f64,
        pitch_rad: f64,
        thrust: f64,
        yaw_rad: f64,
    ) {
        self.sensing.on_target(t_s, roll_rad, pitch_rad);
        let m = output::attitude_target(
            self.target(),
            self.seq_boot_ms,
            roll_rad,
            pitch_rad,
            thrust,
            yaw_rad,
        );
        self.outbox.push(m);
    }

    /// Handle one decoded message received at wall time `now`.
    pub fn on_message(&mut self, header: &MavHeader, msg: &apm::MavMessage, now: Instant) {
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
                return;
            }
            apm::MavMessage::PARAM_REQUEST_READ(m)
                if self.for_us(m.target_system, m.target_component) =>
            {
                let idx = if m.param_index >= 0 {
                    Some(m.param_index as usize)
                } else {
                    m.param_id
                        .to_str()
                        .ok()
                        .and_then(Param::from_name)
                        .map(|p| p as usize)
                };
                if let Some(i) = idx.filter(|i| *i < self.params.count()) {
                    self.push_param(i);
                }
                return;
            }
            apm::MavMessage::PARAM_SET(m) if self.for_us(m.target_system, m.target_component) => {
                let name = m.param_id.to_str().unwrap_or("").to_string();
                self.on_param_set(&name, m.param_value as f64, m.target_component, now);
                return;
            }
            _ if !from_vehicle => return,
            apm::MavMessage::PARAM_VALUE(p) => {
                let name = p.param_id.to_str().unwrap_or("").to_string();
                self.on_autopilot_param(&name, p.param_value as f64, now);
                return;
            }
            _ => {}
        }
        // Messages carrying the autopilot's clock advance it first.
        match msg {
            apm::MavMessage::ATTITUDE(a) => {
                self.clock.update(a.time_boot_ms, now);
                self.seq_boot_ms = a.time_boot_ms;
            }
            apm::MavMessage::GLOBAL_POSITION_INT(g) => self.clock.update(g.time_boot_ms, now),
            apm::MavMessage::SYSTEM_TIME(t) => self.clock.update(t.time_boot_ms, now),
            _ => {}
        }
        let t = self.flight_now(now);
        self.t_s = t;
        match self.v.ingest(msg, t) {
            Input::None => {}
            Input::Attitude => {
                // The measurements take the attitude at its own time stamp, once: a duplicate
                // or a late frame (a damaged link) would read as an attitude that stopped
                // moving, a rate limit that is not there.
                let boot_ms = self.seq_boot_ms;
                // (A clock far behind the last one is a rebooted autopilot: taken.)
                let newer = self
                    .last_attitude_boot_ms
                    .is_none_or(|b| boot_ms > b || b - boot_ms > 10_000);
                if let (Some(yaw), true) = (self.v.yaw_rad, newer) {
                    self.last_attitude_boot_ms = Some(boot_ms);
                    let fit = self.sensing.on_attitude(
                        &self.opts.aircraft.aircraft(),
                        crate::physics::constants::G_MPS2,
                        boot_ms as f64 * 1e-3,
                        self.v.roll_rad,
                        self.v.pitch_rad,
                        yaw,
                    );
                    if let Some(f) = fit {
                        self.add_wind_sample(&f, now);
                    }
                }
                self.step_control(now)
            }
            Input::Airspeed(a) => {
                if let Some(f) = self.sensing.on_airspeed(t, a) {
                    self.add_wind_sample(&f, now);
                }
            }
            Input::Position => {
                self.sensing.set_air_density(self.v.air_density_kg_m3());
                let rel = self.v.rel_alt_m.unwrap_or(f64::NAN);
                let fit = self
                    .sensing
                    .on_position(t, rel, self.v.alt_msl_m, self.v.v_ned_mps);
                // Height above ground: the autopilot's, corrected by a valid rangefinder.
                self.v.h_m = self.sensing.height(t).map(|e| e.h_m).or(self.v.rel_alt_m);
                if let Some(f) = fit {
                    self.add_wind_sample(&f, now);
                }
                if !self.eng.steering() {
                    if let (Some(h), Some(a)) = (self.v.h_m, self.v.true_airspeed_mps()) {
                        self.loiter_seen = Some((h, a));
                    }
                }
                self.check_height(now)
            }
            Input::Wind {
                h_m,
                speed_mps,
                from_rad,
            } => {
                // The NED vector the air moves TO (WIND gives the FROM direction).
                let ned = [-speed_mps * from_rad.cos(), -speed_mps * from_rad.sin()];
                if ned.iter().all(|c| c.is_finite()) && (0.0..80.0).contains(&speed_mps) {
                    self.on_autopilot_wind(ned, now);
                } else {
                    self.reject(format_args!(
                        "WIND speed {speed_mps} direction {} at height {h_m} m",
                        from_rad.to_degrees()
                    ));
                }
            }
            Input::WindNed { h_m, n_mps, e_mps } => {
                if n_mps.is_finite() && e_mps.is_finite() && n_mps.hypot(e_mps) < 80.0 {
                    self.on_autopilot_wind([n_mps, e_mps], now);
                } else {
                    self.reject(format_args!("WIND_COV {n_mps} {e_mps} at height {h_m} m"));
                }
            }
            Input::Battery(id) => self.sensing.on_battery(t, id),
            Input::Rangefinder(r) => {
                self.sensing.on_rangefinder(t, &r);
                if let Some(e) = self.sensing.height(t) {
                    self.v.h_m = Some(e.h_m);
                }
            }
            Input::Solar(p) => {
                self.sensing.on_battery(t, 1);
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
            Input::Rejected(what) => self.reject(format_args!("{what}")),
        }
    }

    /// One sample for the wind-profile fit (the triangle's, or the autopilot's WIND while
    /// no triangle is formed).
    fn add_wind_sample(&mut self, f: &FitSample, now: Instant) {
        if self
            .wind
            .add_weighted(f.h_m, f.speed_mps, f.from_rad, f.weight)
        {
            self.on_wind_sample(now);
        } else {
            self.reject(format_args!(
                "wind sample {:.2} m/s at height {:.1} m",
                f.speed_mps, f.h_m
            ));
        }
    }

    /// The autopilot's WIND (NED vector the air moves TO, m/s): the fallback source of the
    /// fit and the cross-check of the triangle.
    fn on_autopilot_wind(&mut self, ned_mps: [f64; 2], now: Instant) {
        let t = self.flight_now(now);
        if let Some(f) = self.sensing.on_autopilot_wind(t, ned_mps) {
            self.add_wind_sample(&f, now);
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
                .push(output::param_value(d.name, v, i, self.params.count()));
        }
    }

    /// PARAM_SET: a value that is not finite or out of range is refused with a STATUSTEXT,
    /// and the current value is sent back either way (the parameter protocol's ack).
    fn on_param_set(&mut self, name: &str, value: f64, target_compid: u8, now: Instant) {
        let Some(p) = Param::from_name(name) else {
            // Broadcast sets may be for another component; refuse aloud only when addressed.
            if target_compid == self.compid() {
                self.status(
                    apm::MavSeverity::MAV_SEVERITY_ERROR,
                    &format!("param refused: unknown {name}"),
                );
            }
            return;
        };
        match self.params.set(p, value) {
            Ok(()) => self.on_param_changed(p, now),
            Err(e) => self.status(
                apm::MavSeverity::MAV_SEVERITY_ERROR,
                &format!("param refused: {e}"),
            ),
        }
        self.push_param(p as usize);
    }

    fn on_param_changed(&mut self, p: Param, now: Instant) {
        let t = self.flight_now(now);
        match p {
            Param::Enable if !self.params.enabled() => self.disengage("DS_ENABLE=0", t),
            Param::Obj | Param::HMin | Param::HMargin => {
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

    /// A PARAM_VALUE from the autopilot: one of its limits, or nothing of ours.
    fn on_autopilot_param(&mut self, name: &str, value: f64, now: Instant) {
        let t = self.flight_now(now);
        match self.limits.accept(name, value, t) {
            Ok(Some(_)) => self.update_envelope(),
            Ok(None) => {}
            Err(why) => {
                self.reject(format_args!("{why}"));
                self.status(
                    apm::MavSeverity::MAV_SEVERITY_WARNING,
                    &format!("DS: limit refused {why}"),
                );
            }
        }
    }

    /// Recompute the envelope; announce it (and re-plan inside it) when it changed.
    fn update_envelope(&mut self) {
        self.envelope = Envelope::new(
            &self.limits,
            &self.opts.aircraft,
            &self.opts.config.envelope,
        );
        let e = &self.envelope;
        self.sensing.set_limits(AttitudeLimits {
            roll_max_rad: e.bank_max_deg.to_radians().clamp(0.0, 1.5),
            pitch_min_rad: e.pitch_min_deg.to_radians().clamp(-1.5, 0.0),
            pitch_max_rad: e.pitch_max_deg.to_radians().clamp(0.0, 1.5),
        });
        if self.announced == Some(self.envelope) {
            return;
        }
        // Announce once every required limit is in (or when a later read changes it).
        if self.announced.is_none() && !self.limits.missing().is_empty() {
            return;
        }
        let line = self.envelope.line();
        tracing::info!("{line}");
        self.summary.push_event(&line);
        let short = self.envelope.short();
        self.outbox.push(output::statustext(
            apm::MavSeverity::MAV_SEVERITY_INFO,
            &short,
        ));
        if self.announced.is_some() && self.plan.is_some() {
            self.force_replan = true;
        }
        self.announced = Some(self.envelope);
    }

    /// Ask the autopilot for every name of every limit.
    fn request_limits(&mut self, t_s: f64) {
        let target = self.target();
        for n in AutopilotLimits::request_names() {
            self.outbox.push(output::param_request_read(target, n));
        }
        self.limits.requested_s = Some(t_s);
    }

    fn on_heartbeat(&mut self, hb: &apm::HEARTBEAT_DATA, now: Instant) {
        let t = self.flight_now(now);
        self.v.last_hb_wall = Some(now);
        let mode = hb.custom_mode;
        let armed = hb
            .base_mode
            .contains(apm::MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED);
        if !self.v.link_up {
            self.v.link_up = true;
            self.link_since_s = t;
            self.eng = Engagement::Standby(Wait::Start);
            self.planner.no_gain = None;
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
            if self.survey.is_some() && mode != PLANE_MODE_GUIDED {
                self.end_survey(
                    &format!("stopped (mode {})", plane_mode_name(mode)),
                    Engagement::Standby(Wait::Guided(Some(mode))),
                );
            }
            self.v.mode = Some(mode);
        }
        self.v.armed = armed;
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
        if let Some(m) = self.v.measured() {
            let po = self.pull_out_m(&m);
            if po < floor {
                let t = self.flight_now(now);
                let (lift, since) = self.pull_out_lift;
                self.pull_out_lift = (
                    policy::lift_after_pull_out_stop(lift, since, t, floor, po),
                    t,
                );
                // Within STATUSTEXT's 50 characters with the "DS off: " prefix.
                self.disengage(
                    &format!(
                        "pull-out {po:.1}<{floor:.1} m, h {:.1} m {:.1} m/s dn",
                        m.h_m, -m.climb_mps
                    ),
                    t,
                );
            }
        }
    }

    /// The steering floor `DS_HMIN + margin`, m: the margin of the plan held, else the
    /// margin now ([`Self::margin_m`]).
    pub fn floor_m(&self) -> f64 {
        self.params.get(Param::HMin) + self.plan_margin_m.unwrap_or_else(|| self.margin_m())
    }

    /// The planning lift at flight time `t_s` after stops by the pull-out guard, m.
    pub fn pull_out_lift_now(&self, t_s: f64) -> f64 {
        let (lift, since) = self.pull_out_lift;
        policy::pull_out_lift_m(lift, since, t_s)
    }

    /// The floor margin now ([`height::floor_margin_m`]): `DS_HMARGIN`, or when larger the
    /// height source's error and the height below the plan observed while engaged, m.
    pub fn margin_m(&self) -> f64 {
        self.sensing
            .floor_margin_m(self.t_s, self.params.get(Param::HMargin))
    }

    /// Lowest height of a pull-out started now, integrated through the attitude and lift
    /// response measured on this aircraft ([`super::response::pull_out_min_height_m`]), m.
    fn pull_out_m(&self, m: &tracker::Measured) -> f64 {
        self.sensing.pull_out_m(
            &self.opts.aircraft.aircraft(),
            crate::physics::constants::G_MPS2,
            m.h_m,
            m.airspeed_mps,
            m.climb_mps,
            m.roll_rad,
        )
    }

    /// Height and predicted pull-out both at least [`ENGAGE_MARGIN_M`] above the floor: where
    /// the companion may engage and where a recovery may end.
    fn clear_of_floor(&self, m: &tracker::Measured) -> bool {
        let h = self.floor_m() + ENGAGE_MARGIN_M;
        m.h_m >= h && self.pull_out_m(m) >= h
    }

    fn gains(&self) -> tracker::Gains {
        let t = &self.opts.config.tracker;
        tracker::Gains {
            k_height_per_s2: self.params.get(Param::Kh),
            k_climb_per_s: t.k_climb_per_s,
            lead_s: t.lead_s,
            k_energy_per_s: self.params.get(Param::Ke),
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
        self.outbox.push(output::named_value(
            self.seq_boot_ms,
            "DS_CYCLE",
            self.cycles as f64,
        ));
    }

    /// Compute and queue one setpoint (engaged), or one recovery setpoint (recovering).
    fn step_control(&mut self, now: Instant) {
        let mut tr = match &self.eng {
            Engagement::Engaged(tr) => *tr,
            Engagement::Survey(_) => {
                self.step_survey(now);
                return;
            }
            _ => {
                self.step_recovery(now);
                return;
            }
        };
        let t = self.flight_now(now);
        let (Some(m), Some(plan)) = (self.v.measured(), self.plan.as_ref()) else {
            self.disengage("no state or plan", t);
            return;
        };
        let from = self.plan_frame_rad(plan);
        let dt = (t - tr.last_phase_flight_s).clamp(0.0, 1.0);
        let predicted = tr.phase_s.map(|p| p + dt);
        let slew = self.opts.config.tracker.phase_slew;
        let tf = plan.tf_s;
        // On a re-join near the cycle's end the phase may cross it either way: forward is a
        // completed cycle, backward means the next wrap is the one already counted.
        let (ph, rejoin_wraps) = if predicted.is_none() {
            let hint = tr.join_hint_s.take();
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
            -1 => tr.skip_wrap = true,
            _ => {}
        }
        // Cycle wrap: the phase runs forward and jumps back by about t_f.
        if let Some(prev) = tr.phase_s {
            if ph + 0.5 * tf < prev {
                if tr.skip_wrap {
                    tr.skip_wrap = false;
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
        // A join from above: the reference descends onto the plan; the cycles flown meanwhile
        // are counted but their energy is not the plan's (the height lost pays for it).
        let rate = self.opts.config.height.join_descent_mps;
        tr.h_offset_m = height::descend_offset_m(tr.h_offset_m, rate, dt);
        if tr.h_offset_m > 0.0 {
            self.cycle_start_consumed_j = None;
        }
        let sp = tracker::setpoint_raised(
            plan,
            &ac,
            crate::physics::constants::G_MPS2,
            &gains,
            ph,
            from,
            &m,
            tr.h_offset_m,
            rate,
        );
        tr.phase_s = Some(ph);
        tr.last_phase_flight_s = t;
        self.eng = Engagement::Engaged(tr);
        self.last_sp = Some(sp);
        // The tracking error of the cycle itself: not the join's transient (the join accepts
        // `join_height_m` off the plan), so from one period after engaging.
        if t - tr.since_s >= plan.tf_s {
            self.sensing.on_tracking(t, sp.e_h_m);
        }
        let (roll, pitch, thrust) = self.envelope.clip(sp.roll_rad, sp.pitch_rad, sp.thrust);
        self.push_attitude_target(t, roll, pitch, thrust, m.yaw_rad);
        self.summary.setpoints += 1;
    }

    /// Periodic work at wall time `now`: heartbeat, link health, rates, telemetry, planning,
    /// engagement. `last_rx` is when the reader last received any frame (a backlog in the
    /// channel is never mistaken for link loss). Returns a plan request to solve.
    pub fn on_tick(&mut self, now: Instant, last_rx: Option<Instant>) -> Option<PlanRequest> {
        let t = self.flight_now(now);
        let link = self.opts.config.link.clone();
        if t >= self.next_hb_s || self.next_hb_s - t > 10.0 {
            self.next_hb_s = t + 1.0;
            self.outbox.push(output::heartbeat());
        }
        // Link health: flight time since the last autopilot heartbeat, from the wall clock
        // and the measured clock ratio (robust to the first time_boot_ms arriving after it).
        let since_hb = self
            .v
            .last_hb_wall
            .map(|w| now.saturating_duration_since(w).as_secs_f64() * self.clock.rate())
            .unwrap_or(0.0);
        let since_rx = now
            .saturating_duration_since(last_rx.unwrap_or(self.started))
            .as_secs_f64()
            * self.clock.rate();
        if self.v.link_up
            && since_hb > link.heartbeat_timeout_s
            && since_rx > link.heartbeat_timeout_s
        {
            self.v.link_up = false;
            self.disengage("autopilot heartbeat lost", t);
            self.end_survey("stopped (autopilot heartbeat lost)", Engagement::NoLink);
            self.eng = Engagement::NoLink;
            self.status(
                apm::MavSeverity::MAV_SEVERITY_WARNING,
                "DS: autopilot link lost",
            );
        }
        // Message rates (twice, in case the first request was lost).
        if let Some(due) = self.next_rates_s {
            if t >= due && self.v.link_up {
                self.request_rates();
                self.request_limits(t);
                self.rates_sent += 1;
                self.next_rates_s = (self.rates_sent < 2).then_some(t + 2.0);
            }
        }
        // Limits still missing: ask again.
        if self.v.link_up
            && !self.limits.missing().is_empty()
            && self
                .limits
                .requested_s
                .map(|r| t - r >= LIMITS_RETRY_S)
                .unwrap_or(false)
        {
            self.request_limits(t);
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
            self.telemetry();
        }
        self.t_s = t;
        self.sensing.tick(t);
        for e in self.sensing.take_events() {
            self.status(apm::MavSeverity::MAV_SEVERITY_INFO, &e);
        }
        if self.wind.estimate().fitted_exponent {
            // Identified: a later loss of the shape may be surveyed again.
            self.survey_tried = false;
        }
        let req = self.maybe_plan(now);
        self.maybe_engage(now);
        req
    }

    fn request_rates(&mut self) {
        let l = &self.opts.config.link;
        let list = [
            (30u32, l.state_rate_hz),
            (33, l.state_rate_hz),
            (74, l.state_rate_hz),
            (168, l.wind_rate_hz),
            (147, l.battery_rate_hz),
            (2, l.battery_rate_hz),
            // DISTANCE_SENSOR: a downward rangefinder's height above ground, when fitted.
            (132, l.state_rate_hz),
        ];
        let t = self.target();
        for (id, hz) in list {
            self.outbox.push(output::message_interval(t, id, hz));
        }
    }

    fn telemetry(&mut self) {
        let w = self.wind.estimate();
        let (att, _) = self.solar.factor();
        let code = self.eng.code(self.plan.is_some());
        let mut vals: Vec<(&str, f64)> = vec![
            ("DS_STATE", code as u8 as f64),
            ("DS_VR", w.v_ref_mps),
            ("DS_P", w.exponent),
            ("DS_WDIR", w.from_rad.to_degrees()),
            ("DS_WCONF", w.confidence),
            ("DS_ATTEN", att),
            ("DS_CYCLES", self.cycles as f64),
            ("DS_WSRC", self.sensing.wind_source().code() as f64),
            ("DS_WMOD", wind_model_code(&w) as f64),
            ("DS_PSRC", self.sensing.solar_source().code() as f64),
            ("DS_HMRG", self.margin_m()),
            ("DS_FLOOR", self.floor_m()),
            ("DS_TAU", self.sensing.response().pitch_tau_s),
            ("DS_KL", self.sensing.response().lift_factor),
        ];
        // Rate limits, deg/s, once one was identified.
        let r = self.sensing.response();
        for (name, v) in [
            ("DS_RRATE", r.roll_rate_max),
            ("DS_QRATE", r.pitch_rate_max),
        ] {
            if v.is_finite() {
                vals.push((name, v.to_degrees()));
            }
        }
        if let Some(e) = self.sensing.height(self.t_s) {
            vals.push(("DS_HSRC", e.source.code() as f64));
        }
        if let Some(d) = self.sensing.wind_disagreement_mps() {
            vals.push(("DS_WDIFF", d));
        }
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
            if let Some(l) = &self.planner.held_loiter {
                vals.push(("DS_P_LOIT", l.avg_net_power_w));
                vals.push(("DS_GAIN_LT", p.avg_net_power_w - l.avg_net_power_w));
            }
        }
        if self.last_e_meas_j.is_finite() {
            vals.push(("DS_E_MEAS", self.last_e_meas_j));
        }
        if let Some(sp) = &self.last_sp {
            vals.push(("DS_PHASE", sp.phase_s));
            vals.push(("DS_EH", sp.e_h_m));
        }
        for (n, v) in vals {
            let m = output::named_value(self.seq_boot_ms, n, v);
            self.outbox.push(m);
        }
    }

    /// The wind FROM direction `plan` is flown in ([`tracker::frame_from_rad`]).
    fn plan_frame_rad(&self, plan: &Plan) -> f64 {
        let w = self.wind.estimate();
        tracker::frame_from_rad(w.from_rad, w.v_ref_mps, plan.wind.from_rad)
    }

    fn wind_ok(&self) -> Result<(), String> {
        let w = self.wind.estimate();
        let wmin = self.params.get(Param::WMin);
        let wmax = self.opts.config.envelope.wind_max_mps;
        if w.v_ref_mps < wmin {
            Err(format!("wind {:.1} m/s < DS_WMIN {wmin:.1}", w.v_ref_mps))
        } else if w.v_ref_mps > wmax {
            Err(format!("wind {:.1} m/s > {wmax:.1}", w.v_ref_mps))
        } else {
            Ok(())
        }
    }

    fn thresholds(&self) -> Thresholds {
        Thresholds {
            v_ref_mps: self.params.get(Param::RpVr),
            exponent: self.params.get(Param::RpP),
            sun_frac: self.params.get(Param::RpSun),
            soc: self.params.get(Param::RpSoc),
            cycles: self.params.get(Param::RpCyc),
        }
    }

    fn maybe_plan(&mut self, now: Instant) -> Option<PlanRequest> {
        if self.preflight || self.planner.busy || !self.v.link_up {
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
                self.plan_margin_m = None;
                self.disengage(&why, t);
                self.planner.no_gain = Some(why.clone());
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
        let planned = self.plan.as_ref().map(|pl| {
            let (v_ref_mps, exponent) = match pl.wind.profile {
                crate::physics::wind::WindProfile::PowerLaw {
                    v_ref_mps,
                    exponent,
                    ..
                } => (v_ref_mps, exponent),
                _ => (0.0, 0.0),
            };
            Conditions {
                v_ref_mps,
                exponent,
                i1_w: pl.i1_w,
                soc: pl.soc,
                margin_m: self.plan_margin_m.unwrap_or(f64::NAN),
                lift_m: self.plan_lift_m,
            }
        });
        let margin = self.margin_m();
        let current = Conditions {
            v_ref_mps: w.v_ref_mps,
            exponent: w.exponent,
            i1_w: i1,
            soc: self.v.soc,
            margin_m: margin,
            lift_m: self.pull_out_lift_now(t),
        };
        let why = policy::replan_reason(
            planned.as_ref(),
            &current,
            self.force_replan,
            self.cycles - self.planner.cycles_at_plan,
            &self.thresholds(),
        )?;
        self.force_replan = false;
        // Same conditions only when the estimate has not moved at all (within a tenth of the
        // re-plan thresholds): otherwise the new plan is for new conditions and is flown.
        let th = self.thresholds();
        let same = planned
            .map(|pl| {
                (current.v_ref_mps - pl.v_ref_mps).abs() <= 0.1 * th.v_ref_mps
                    && (current.exponent - pl.exponent).abs() <= 0.1 * th.exponent
                    && !policy::sun_moved(pl.i1_w, current.i1_w, 0.1 * th.sun_frac)
            })
            .unwrap_or(false);
        self.planner.pending_reason = Some(why).filter(|r| !r.same_conditions() || same);
        self.planner.pending_loiter = self.loiter_baseline(&w, &sun, att);
        self.planner.pending_margin_m = Some(margin);
        self.planner.pending_lift_m = Some(current.lift_m);
        let with_no_wind = self.planner.no_wind_w.is_none()
            || policy::sun_moved(self.planner.no_wind_i1, i1, self.params.get(Param::RpSun));
        let p = &self.opts.config.planner;
        let full = policy::full_search_due(
            self.planner.warm.is_some(),
            self.planner.recheck,
            self.planner.last_full_flight_s,
            t,
            p.full_search_s,
        );
        self.planner.pending_full = full;
        self.planner.recheck = false;
        if full {
            self.planner.last_full_flight_s = Some(t);
        }
        self.planner.busy = true;
        self.planner.last_start_flight_s = Some(t);
        self.planner.cycles_at_plan = self.cycles;
        tracing::info!("re-plan: {why}{}", if full { " (full search)" } else { "" });
        let env = &self.opts.config.envelope;
        Some(PlanRequest {
            aircraft: self.planner_aircraft(),
            wind: w.field(),
            sun,
            attenuation: att,
            h_clearance_m: self.params.get(Param::HMin)
                + margin
                + env.plan_clearance_m
                + current.lift_m,
            air_density_kg_m3: self.v.air_density_kg_m3(),
            nodes: p.nodes,
            control_rate_weight_w: p.control_rate_weight_w,
            objective: crate::optim::Objective::from_code(self.params.get(Param::Obj))
                .unwrap_or_default(),
            max_iter: p.max_iter,
            deadline: now + Duration::from_secs_f64(p.deadline_s),
            with_no_wind,
            soc: self.v.soc,
            warm: self.planner.warm.clone(),
            warm_no_wind: self.planner.warm_no_wind.clone(),
            full_search: full,
        })
    }

    /// What the aircraft does if the companion does nothing, in the estimated wind: the
    /// autopilot's loiter at its cruise airspeed (else the airspeed it was seen flying), at the
    /// height it was seen loitering (else the current one), on its `WP_LOITER_RAD` circle.
    /// True airspeed of an equivalent airspeed in the flight's air, m/s.
    fn tas_mps(&self, eas_mps: f64) -> f64 {
        crate::physics::atmosphere::tas_from_eas_in_mps(eas_mps, self.v.air_density_kg_m3())
    }

    /// The aircraft the planner flies: the envelope's limits, its lowest airspeed (the
    /// autopilot's, an equivalent airspeed) as the true airspeed of the flight's air.
    fn planner_aircraft(&self) -> crate::config::aircraft::AircraftFile {
        let mut a = self.envelope.aircraft_for_planner(&self.opts.aircraft);
        a.v_min_mps = self.tas_mps(a.v_min_mps);
        a
    }

    fn loiter_baseline(
        &self,
        w: &profile_fit::WindEstimate,
        sun: &Sun,
        att: f64,
    ) -> Option<LoiterPower> {
        let ac = self.planner_aircraft();
        let mut model = crate::physics::dynamics::FlightModel::new(ac.aircraft(), w.field());
        model.rho_kg_m3 = self.v.air_density_kg_m3();
        let v = self
            .envelope
            .v_cruise_mps
            .map(|v| self.tas_mps(v))
            .or(self.loiter_seen.map(|l| l.1))?;
        let h = self.loiter_seen.map(|l| l.0).or(self.v.h_m)?;
        let (r, sign) = self
            .limits
            .get(Limit::LoiterRadius)
            .map(|r| (r.value.abs(), r.value.signum()))
            .unwrap_or((DEFAULT_LOITER_RADIUS_M, 1.0));
        let i1 = planner::i1_w(&self.opts.aircraft, sun, att);
        let sun_dir = sun.dir_wind_frame(w.from_rad);
        let l = Loiter {
            v_mps: v,
            h_m: h,
            radius_m: r,
            turn_sign: sign,
        };
        loiter_power(&model, sun_dir, i1, &l, 360)
    }

    /// A solve finished (received at wall time `now`).
    pub fn on_plan(&mut self, out: PlanOutcome, now: Instant) {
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
                if p.wind.profile.v_ref_mps() < tracker::CALM_FRAME_MPS {
                    // A calm cycle is the same at any height: flown where the plan held is
                    // (else where the aircraft loitered, else where it is).
                    let h = self
                        .plan
                        .as_ref()
                        .map(|q| q.mean_height_m())
                        .or(self.loiter_seen.map(|l| l.0))
                        .or(self.v.h_m);
                    if let Some(h) = h {
                        let clearance = self.params.get(Param::HMin)
                            + self.planner.pending_margin_m.unwrap_or(0.0)
                            + self.opts.config.envelope.plan_clearance_m
                            + self.planner.pending_lift_m.unwrap_or(0.0);
                        p = p.moved_to_height(h, clearance, 0.5 * self.opts.aircraft.wing_span_m);
                    }
                }
                self.planner.no_wind_i1 = p.i1_w;
                if p.no_wind_power_w.is_none() {
                    p.no_wind_power_w = self.planner.no_wind_w;
                }
                let loiter = self.planner.pending_loiter.take();
                let reason = self.planner.pending_reason.take();
                let loiter_w = loiter.map(|l| l.avg_net_power_w);
                let baseline = loiter_w.or(p.no_wind_power_w);
                let fig = |x: Option<f64>| x.map(|g| format!("{g:.1}")).unwrap_or("?".into());
                self.status(
                    apm::MavSeverity::MAV_SEVERITY_INFO,
                    &format!(
                        "plan {:.1}W loiter {}W no-wind {}W tf {:.0}s {:.0}ms",
                        p.avg_net_power_w,
                        fig(loiter_w),
                        fig(p.no_wind_power_w),
                        p.tf_s,
                        out.solve_ms
                    ),
                );
                self.summary.loiter_w = loiter_w.or(self.summary.loiter_w);
                self.summary.no_wind_w = p.no_wind_power_w.or(self.summary.no_wind_w);
                let min_gain = self.params.get(Param::GainMin);
                // The held plan's baseline of the same kind as the new one's (the loiter, else
                // the no-wind figure), so the two are compared in the same conditions.
                let held_loiter_w = self.planner.held_loiter.map(|l| l.avg_net_power_w);
                let held = self.plan.as_ref().map(|q| policy::Figures {
                    power_w: q.avg_net_power_w,
                    baseline_w: match (loiter_w, held_loiter_w) {
                        (Some(_), Some(h)) => Some(h),
                        (None, None) => q.no_wind_power_w,
                        _ => None,
                    },
                });
                let new = policy::Figures {
                    power_w: p.avg_net_power_w,
                    baseline_w: baseline,
                };
                match policy::judge_plan(&new, held.as_ref(), reason, min_gain) {
                    PlanDecision::KeepCurrent { new_w, current_w } => {
                        self.summary.kept_plans += 1;
                        self.status(
                            apm::MavSeverity::MAV_SEVERITY_INFO,
                            &format!("re-plan {new_w:.1}W < flown {current_w:.1}W here: kept"),
                        );
                        return;
                    }
                    PlanDecision::NoGain { gain_w, .. }
                        if policy::recheck_no_gain(
                            self.planner.pending_full,
                            self.planner.last_full_flight_s,
                            t,
                        ) =>
                    {
                        // A warm re-plan follows its start's basin, which moved conditions can
                        // make a poor one: a full search checks the verdict before the
                        // companion acts on it (the plan held, if any, is kept meanwhile).
                        self.planner.warm = out.warm;
                        self.planner.recheck = true;
                        self.force_replan = true;
                        self.status(
                            apm::MavSeverity::MAV_SEVERITY_INFO,
                            &format!("re-plan gains {} W: full search", fig(gain_w)),
                        );
                        return;
                    }
                    PlanDecision::NoGain {
                        gain_w,
                        threshold_w,
                    } => {
                        self.planner.warm = out.warm;
                        self.save_cache();
                        self.disengage("DS gains nothing", t);
                        self.plan = None;
                        self.plan_margin_m = None;
                        self.planner.pending_margin_m = None;
                        self.planner.pending_lift_m = None;
                        self.planner.held_loiter = None;
                        let over = if loiter_w.is_some() {
                            "the loiter"
                        } else {
                            "no wind"
                        };
                        let why = format!("{} W < {threshold_w:.1} W over {over}", fig(gain_w));
                        self.status(
                            apm::MavSeverity::MAV_SEVERITY_NOTICE,
                            &format!("DS gains nothing: {why}"),
                        );
                        self.planner.no_gain = Some(why);
                        return;
                    }
                    PlanDecision::Fly { .. } => {}
                }
                self.planner.warm = out.warm;
                self.save_cache();
                self.summary.plans += 1;
                self.summary.plan_e_cycle_j = Some(p.energy.sp_j());
                self.planner.held_loiter = loiter;
                self.planner.no_gain = None;
                let old_tf = self.plan.as_ref().map(|q| q.tf_s);
                let new_tf = p.tf_s;
                // The profile is fitted, and its models compared, over the band this cycle
                // flies.
                self.wind.set_band(plan_band_m(&p));
                if let Some(m) = self.planner.pending_margin_m.take() {
                    self.plan_margin_m = Some(m);
                }
                if let Some(l) = self.planner.pending_lift_m.take() {
                    self.plan_lift_m = l;
                }
                self.plan = Some(p);
                if let Engagement::Engaged(tr) = &mut self.eng {
                    // Re-join the new plan at the heading-matched phase nearest to where the
                    // old one was (plans warm-started from each other are alike).
                    tr.join_hint_s = match (tr.phase_s, old_tf) {
                        (Some(ph), Some(tf)) if tf > 0.0 => Some(ph * new_tf / tf),
                        _ => None,
                    };
                    tr.phase_s = None;
                }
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
        if self.preflight {
            return;
        }
        let t = self.flight_now(now);
        let perm = permission(self.v.link_up, self.v.mode, self.params.enabled());
        match &self.eng {
            Engagement::Engaged(_) => {
                if perm.is_some() {
                    self.disengage("not allowed", t);
                } else if self.plan.is_none() {
                    self.disengage("no valid plan", t);
                }
                return;
            }
            Engagement::Survey(_) => {
                if let Some(w) = perm {
                    self.end_survey("stopped (not allowed)", Engagement::Standby(w));
                }
                return;
            }
            Engagement::NoLink | Engagement::Recovering(_) => return,
            Engagement::Standby(_) => {}
        }
        // A profile the fit cannot identify is surveyed before deciding (also when the
        // plan made with the configured shape gains nothing).
        let survey = self.survey_needed();
        if let Some(why) = &self.planner.no_gain {
            if !(survey && perm.is_none()) {
                self.eng = Engagement::Standby(Wait::NoGain(why.clone()));
                return;
            }
        }
        if let Some(w) = perm {
            self.eng = Engagement::Standby(w);
            return;
        }
        if self.plan.is_none() && !survey {
            self.eng = Engagement::Standby(Wait::Plan);
            return;
        }
        if let Some(c) = self.checks(now).into_iter().find(|c| c.required && !c.pass) {
            let why = format!("{}: {}", c.name, c.detail);
            // Rates need a window of samples after the link comes up: only then a refusal.
            let settling = t - self.link_since_s < 3.0 * super::vehicle::RATE_WINDOW_S;
            if !settling {
                self.refuse(&why, t);
            }
            self.eng = Engagement::Standby(Wait::Input(why));
            return;
        }
        // The limits again before engaging (they may have been changed since they were read).
        if !self.limits.fresh(t) {
            if self
                .limits
                .requested_s
                .map(|r| t - r >= LIMITS_RETRY_S)
                .unwrap_or(true)
            {
                self.request_limits(t);
            }
            self.eng = Engagement::Standby(Wait::Input("autopilot limits (reading)".into()));
            return;
        }
        let Some(m) = self.v.measured() else {
            self.eng = Engagement::Standby(Wait::Input(self.missing_state()));
            return;
        };
        let env = &self.opts.config.envelope;
        let (v_lo, v_hi) = self.envelope.v_engage_mps;
        // The margin on the predicted pull-out too, so a join is not undone by the height
        // guard's next check (engage, disengage, engage within milliseconds).
        if !self.clear_of_floor(&m) {
            let floor = self.floor_m() + ENGAGE_MARGIN_M;
            self.eng = Engagement::Standby(Wait::Envelope(format!(
                "h {:.1} m or its pull-out below {floor:.1} m",
                m.h_m
            )));
            return;
        }
        // The autopilot's airspeed limits are equivalent airspeeds.
        if m.eas_mps() < v_lo || m.eas_mps() > v_hi {
            self.eng = Engagement::Standby(Wait::Envelope(format!(
                "airspeed {:.1} m/s outside {v_lo:.1}..{v_hi:.1}",
                m.eas_mps()
            )));
            return;
        }
        if survey {
            self.start_survey(now);
            return;
        }
        let Some(plan) = self.plan.as_ref() else {
            self.eng = Engagement::Standby(Wait::Plan);
            return;
        };
        if let Err(why) = self.wind_ok() {
            self.eng = Engagement::Standby(Wait::Wind(why));
            return;
        }
        let from = self.plan_frame_rad(plan);
        let Some(ph) = tracker::join_phase(plan, &m, from, None) else {
            self.eng = Engagement::Standby(Wait::Join("heading outside the plan".into()));
            return;
        };
        let (xs, _) = plan.sample(ph);
        // How much of the plan the approach's loiter (its height, the airspeed flown) meets:
        // a plan it seldom meets is joined from above.
        let near = height::near_fraction(
            plan.states.iter().map(|x| (x.h_m, x.v_mps)),
            self.approach_height_m(plan),
            m.airspeed_mps,
            env.join_height_m,
            env.join_speed_mps,
        );
        let offset = height::join_offset_m(
            xs.h_m,
            m.h_m,
            near,
            env.join_height_m,
            self.opts.config.height.join_above_max_m,
        );
        let Some(offset) = offset.filter(|&o| {
            height::join_speed_ok(
                xs.v_mps,
                m.airspeed_mps,
                o,
                env.join_speed_mps,
                env.join_height_m,
                self.opts.config.height.join_above_max_m,
            )
        }) else {
            self.eng = Engagement::Standby(Wait::Join(format!(
                "h {:.1} m (plan {:.1}), airspeed {:.1} m/s (plan {:.1})",
                m.h_m, xs.h_m, m.airspeed_mps, xs.v_mps
            )));
            self.approach(now);
            return;
        };
        let tf = plan.tf_s;
        let mut tr = Tracking::new(t);
        tr.h_offset_m = offset;
        self.eng = Engagement::Engaged(tr);
        self.cycle_start_consumed_j = None;
        let descent = if offset > 0.0 {
            format!(", {offset:.0}m above")
        } else {
            String::new()
        };
        self.status(
            apm::MavSeverity::MAV_SEVERITY_NOTICE,
            &format!(
                "DS engaged at phase {:.1}/{:.1}s h {:.1}m{descent}",
                ph, tf, m.h_m
            ),
        );
        self.step_control(now);
    }

    /// The rate requested for a stream, Hz.
    fn requested_hz(&self, s: Stream) -> f64 {
        let l = &self.opts.config.link;
        match s {
            Stream::Attitude | Stream::Position | Stream::Airspeed => l.state_rate_hz,
            Stream::Wind => l.wind_rate_hz,
            Stream::Battery | Stream::Time => l.battery_rate_hz,
        }
    }

    /// Every check the companion makes before it engages, at wall time `now`: the autopilot's
    /// limits, the required inputs and their stream rates (and, reported only, the battery).
    pub fn checks(&self, now: Instant) -> Vec<Check> {
        let t = self.flight_now(now);
        let mut out = Vec::new();
        let mut add = |name: &str, pass: bool, required: bool, detail: String| {
            out.push(Check {
                name: name.to_string(),
                pass,
                required,
                detail,
            })
        };
        add(
            "autopilot heartbeat",
            self.v.link_up,
            true,
            match (self.v.link_up, self.v.mode) {
                (true, Some(m)) => format!(
                    "sys {} comp {}, mode {}",
                    self.v.sysid.unwrap_or(0),
                    self.v.compid,
                    plane_mode_name(m)
                ),
                _ => "none".to_string(),
            },
        );
        for l in Limit::ALL {
            let names: Vec<&str> = l.names().iter().map(|(n, _)| *n).collect();
            match self.limits.get(l) {
                // Shortest form of the f32 the autopilot sent (7.8, not 7.800000190734863).
                Some(r) => add(
                    l.label(),
                    true,
                    l.required(),
                    format!("{} = {}", r.name, r.value as f32),
                ),
                None if l.required() => add(
                    l.label(),
                    false,
                    true,
                    format!("not answered ({})", names.join(" or ")),
                ),
                None => add(
                    l.label(),
                    true,
                    false,
                    format!(
                        "not answered ({}): {}",
                        names.join(" or "),
                        match l {
                            Limit::ThrottleMax => "assumed 100 %".to_string(),
                            Limit::LoiterRadius =>
                                format!("assumed {DEFAULT_LOITER_RADIUS_M:.0} m clockwise"),
                            Limit::AirspeedCruise => {
                                "loiter baseline at the airspeed seen".to_string()
                            }
                            _ => "assumed unlimited".to_string(),
                        }
                    ),
                ),
            }
        }
        let have = |o: bool, what: &str| {
            if o {
                "present".to_string()
            } else {
                format!("no {what}")
            }
        };
        add(
            "airspeed",
            self.v.airspeed_mps.is_some(),
            true,
            match self.v.airspeed_mps {
                Some(a) => format!("{a:.1} m/s"),
                None => "no VFR_HUD airspeed".into(),
            },
        );
        add(
            "position",
            self.v.lat_deg.is_some() && self.v.h_m.is_some(),
            true,
            match (self.v.lat_deg, self.v.lon_deg, self.v.h_m) {
                (Some(la), Some(lo), Some(h)) => {
                    format!(
                        "{la:.5} {lo:.5}, h {h:.1} m ({})",
                        self.height_source_name()
                    )
                }
                _ => "no GLOBAL_POSITION_INT".into(),
            },
        );
        add(
            "attitude",
            self.v.yaw_rad.is_some(),
            true,
            have(self.v.yaw_rad.is_some(), "ATTITUDE"),
        );
        add(
            "time",
            self.v.unix_offset_s.is_some(),
            true,
            have(self.v.unix_offset_s.is_some(), "SYSTEM_TIME with UTC"),
        );
        let (wind_n, _) = self.wind.counts();
        add(
            "wind",
            wind_n > 0,
            true,
            if wind_n > 0 {
                format!("{wind_n} samples")
            } else {
                "no WIND sample".into()
            },
        );
        for s in [
            Stream::Attitude,
            Stream::Position,
            Stream::Airspeed,
            Stream::Wind,
            Stream::Time,
            Stream::Battery,
        ] {
            let req = self.requested_hz(s);
            let required = s != Stream::Battery;
            let (pass, detail) = match self.v.stream(s).rate_at(t) {
                None => (false, "not measured yet".to_string()),
                Some(r) if r < MIN_RATE_FRACTION * req => (
                    false,
                    format!(
                        "{r:.1} Hz, below {:.0} % of the {req:.1} Hz requested",
                        100.0 * MIN_RATE_FRACTION
                    ),
                ),
                Some(r) => (true, format!("{r:.1} Hz (requested {req:.1})")),
            };
            add(&format!("{} rate", s.name()), pass, required, detail);
        }
        add(
            "solar input",
            self.v.solar_w.is_some(),
            false,
            match (self.v.solar_w, self.sensing.solar_source()) {
                (Some(w), _) => format!("MPPT (BATTERY_STATUS instance 1): {w:.1} W"),
                (None, SolarSource::SunModel) => {
                    "sun model (no MPPT BATTERY_STATUS instance 1)".into()
                }
                (None, _) => "no BATTERY_STATUS instance 1 yet: sun model".into(),
            },
        );
        let w = self.wind.estimate();
        let src = self.sensing.wind_source();
        add(
            "wind source",
            src == super::wind_estimate::WindSource::Triangle,
            false,
            format!(
                "{}, {} (V_R {:.1} m/s, p {:.2}, confidence {:.2}){}",
                src.name(),
                w.model_name(),
                w.v_ref_mps,
                w.exponent,
                w.confidence,
                self.sensing
                    .wind_disagreement_mps()
                    .map(|d| format!(", autopilot WIND differs by {d:.1} m/s"))
                    .unwrap_or_default()
            ),
        );
        add(
            "height source",
            true,
            false,
            match self.sensing.height(t) {
                Some(e) => format!(
                    "{} (1-sigma {:.2} m), floor {:.1} m = DS_HMIN {:.1} + margin {:.1} m{}",
                    e.source.name(),
                    e.sigma_m,
                    self.floor_m(),
                    self.params.get(Param::HMin),
                    self.floor_m() - self.params.get(Param::HMin),
                    if self.sensing.rangefinder_present() {
                        ""
                    } else {
                        ", no rangefinder"
                    }
                ),
                None => "no height yet".into(),
            },
        );
        let r = self.sensing.response();
        add(
            "response",
            r.identified,
            false,
            format!(
                "pitch tau {:.2} s, lift factor {:.2} ({})",
                r.pitch_tau_s,
                r.lift_factor,
                if r.identified {
                    "measured"
                } else {
                    "assumed until measured"
                }
            ),
        );
        out
    }

    /// Name of the height source in use.
    fn height_source_name(&self) -> &'static str {
        self.sensing
            .height(self.t_s)
            .map(|e| e.source.name())
            .unwrap_or("none")
    }

    /// One line: the wind source and model, the height source and margin, the solar input
    /// and the response in use.
    pub fn sensing_line(&self) -> String {
        let w = self.wind.estimate();
        let r = self.sensing.response();
        format!(
            "wind from {} ({}), height {} (floor margin {:.1} m), solar {}, pitch tau {:.2} s ({}), lift factor {:.2}",
            self.sensing.wind_source().name(),
            w.model_name(),
            self.height_source_name(),
            self.floor_m() - self.params.get(Param::HMin),
            match self.sensing.solar_source() {
                SolarSource::Mppt => "MPPT",
                SolarSource::SunModel => "sun model (no MPPT instance)",
                SolarSource::Unknown => "not known yet",
            },
            r.pitch_tau_s,
            if r.identified { "measured" } else { "assumed" },
            r.lift_factor
        )
    }

    /// A survey is wanted: enabled, the fit has not identified the profile and none was
    /// flown since it last did, the strength settled on the estimator's sample count, a wind
    /// worth soaring in, and a first decision made with the configured shape (a plan, or a
    /// plan that gains nothing).
    fn survey_needed(&self) -> bool {
        let w = self.wind.estimate();
        self.opts.config.survey.enabled
            && !self.preflight
            && !self.survey_tried
            && !w.fitted_exponent
            && w.samples >= self.opts.config.estimator.min_samples
            && (self.plan.is_some() || self.planner.no_gain.is_some())
            && self.wind_ok().is_ok()
    }

    /// The band a cycle would use: the plan's heights, or `span_m` above the floor and the
    /// plan clearance before a plan, m.
    fn cycle_band_m(&self) -> (f64, f64) {
        match self.plan.as_ref().and_then(plan_band_m) {
            Some(b) => b,
            None => {
                let lo = self.floor_m() + self.opts.config.envelope.plan_clearance_m;
                (lo, lo + self.opts.config.survey.span_m)
            }
        }
    }

    fn start_survey(&mut self, now: Instant) {
        let t = self.flight_now(now);
        self.survey_tried = true;
        let band = self.cycle_band_m();
        let cfg = &self.opts.config.survey;
        let (v_lo, v_hi) = self.envelope.v_engage_mps;
        let set = survey::SurveySettings {
            bank_rad: cfg.bank_rad,
            descent_mps: cfg.descent_mps,
            climb_mps: cfg.climb_mps,
            timeout_s: cfg.timeout_s,
            // Between the lowest engage speed and cruise, well away from the stall.
            v_target_mps: self
                .envelope
                .v_cruise_mps
                .unwrap_or(1.5 * v_lo)
                .clamp(v_lo + 2.0, v_hi.max(v_lo + 2.0)),
            ..Default::default()
        };
        match survey::Survey::new(set, band, self.floor_m()) {
            Some(sv) => {
                let (lo, hi) = sv.band_m();
                self.status(
                    apm::MavSeverity::MAV_SEVERITY_NOTICE,
                    &format!("DS survey {lo:.0}-{hi:.0} m: wind profile not identified"),
                );
                self.survey = Some(sv);
                self.eng = Engagement::Survey(engagement::Survey {
                    since_s: t,
                    target_h_m: hi,
                });
                self.step_survey(now);
            }
            None => self.status(
                apm::MavSeverity::MAV_SEVERITY_WARNING,
                &format!(
                    "DS survey: band {:.0}-{:.0} m too thin above the floor",
                    band.0, band.1
                ),
            ),
        }
    }

    /// End the survey (no-op when none runs), saying what the fit found, and continue in
    /// `next`.
    fn end_survey(&mut self, why: &str, next: Engagement) {
        let Some(sv) = self.survey.take() else {
            return;
        };
        let since = match &self.eng {
            Engagement::Survey(s) => s.since_s,
            _ => self.t_s,
        };
        let w = self.wind.estimate();
        self.status(
            apm::MavSeverity::MAV_SEVERITY_NOTICE,
            &format!(
                "DS survey {why}: {:.0}-{:.0} m, {:.0} s, p {:.2}, conf {:.2}",
                sv.flown_m.0,
                sv.flown_m.1,
                (self.t_s - since).max(0.0),
                w.exponent,
                w.confidence
            ),
        );
        self.eng = next;
        // Decide again with the profile the survey identified.
        self.force_replan = true;
        self.planner.last_start_flight_s = None;
        self.planner.no_gain = None;
    }

    /// Stream the survey's attitude target (on each ATTITUDE while a survey runs).
    fn step_survey(&mut self, now: Instant) {
        if self.survey.is_none() {
            return;
        }
        let t = self.flight_now(now);
        let Some(m) = self.v.measured() else {
            self.end_survey("stopped (no state)", Engagement::Standby(Wait::Start));
            return;
        };
        if !self.v.link_up || self.v.mode != Some(PLANE_MODE_GUIDED) {
            self.end_survey("stopped (not GUIDED)", Engagement::Standby(Wait::Start));
            return;
        }
        let ac = self.opts.aircraft.aircraft();
        let lim = self.sensing.limits();
        let limits = survey::SurveyLimits {
            floor_m: self.floor_m(),
            v_min_mps: self.envelope.v_engage_mps.0,
            v_max_mps: self.envelope.v_engage_mps.1,
            roll_max_rad: lim.roll_max_rad.min(ac.bank_max_rad),
            pitch_min_rad: lim.pitch_min_rad,
            pitch_max_rad: lim.pitch_max_rad,
        };
        let st = survey::SurveyState {
            t_s: t,
            h_m: m.h_m,
            climb_mps: m.climb_mps,
            airspeed_mps: m.eas_mps(),
            pull_out_m: self.pull_out_m(&m),
        };
        let Some(sv) = self.survey.as_mut() else {
            return;
        };
        let step = sv.step(&ac, crate::physics::constants::G_MPS2, &limits, &st);
        let (lo, hi) = sv.band_m();
        match step {
            survey::SurveyStep::Fly {
                roll_rad,
                pitch_rad,
                thrust,
                leg,
            } => {
                if let Engagement::Survey(s) = &mut self.eng {
                    s.target_h_m = if leg == survey::Leg::Down { lo } else { hi };
                }
                let (roll, pitch, thrust) = self.envelope.clip(roll_rad, pitch_rad, thrust);
                self.push_attitude_target(t, roll, pitch, thrust, m.yaw_rad);
                self.summary.survey_setpoints += 1;
            }
            survey::SurveyStep::Done => {
                // The autopilot holds the last target until its GUID_TIMEOUT: level it off
                // (the climb's full throttle would zoom it far above the band).
                let (roll, pitch, thrust) = survey::level_target(
                    &ac,
                    crate::physics::constants::G_MPS2,
                    m.eas_mps(),
                    self.opts.config.survey.bank_rad,
                );
                let (roll, pitch, thrust) = self.envelope.clip(roll, pitch, thrust);
                self.push_attitude_target(t, roll, pitch, thrust, m.yaw_rad);
                self.end_survey("done", Engagement::Standby(Wait::Start));
            }
            survey::SurveyStep::Abort(why) => {
                // Hand back through the recovery: wings level and a climb.
                self.end_survey(
                    &format!("aborted ({why})"),
                    Engagement::Recovering(Recovery { since_s: t }),
                );
                self.summary.recoveries += 1;
            }
        }
    }

    /// Refuse to engage, saying why (again when the reason changes, or after 30 s).
    fn refuse(&mut self, why: &str, t_s: f64) {
        let repeat = match &self.refused {
            Some((w, at)) => w != why || t_s - at > 30.0,
            None => true,
        };
        if repeat {
            self.refused = Some((why.to_string(), t_s));
            self.status(
                apm::MavSeverity::MAV_SEVERITY_WARNING,
                &format!("DS refused: {why}"),
            );
        }
    }

    /// Which of the tracker's inputs is missing.
    fn missing_state(&self) -> String {
        let mut miss = Vec::new();
        if self.v.airspeed_mps.is_none() {
            miss.push("airspeed");
        }
        if self.v.yaw_rad.is_none() {
            miss.push("attitude");
        }
        if self.v.h_m.is_none() {
            miss.push("height");
        }
        miss.join(", ")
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
        let v_mean = plan.states.iter().map(|x| x.v_mps).sum::<f64>() / n;
        let h_join = self.approach_height_m(plan);
        let radius = (v_mean * plan.tf_s / std::f64::consts::TAU).clamp(10.0, 500.0);
        // psi increasing is clockwise seen from above; DO_REPOSITION param4 != 0 is CCW.
        let ccw = plan.turn_sign < 0.0;
        self.next_reposition_s = t + 10.0;
        let m = output::reposition(self.target(), lat, lon, h_join, radius, ccw);
        self.outbox.push(m);
        tracing::info!("approach: guided loiter at {h_join:.1} m, radius {radius:.0} m");
    }

    /// The height the approach brings the guided loiter to for `plan`
    /// ([`height::approach_height_m`]), m.
    fn approach_height_m(&self, plan: &Plan) -> f64 {
        height::approach_height_m(
            plan_mean_h_m(plan),
            self.floor_m(),
            self.opts.config.height.safe_join_m,
        )
    }

    /// A live snapshot for progress displays.
    pub fn snapshot(&self, now: Instant) -> Snapshot {
        Snapshot {
            state: self.eng.code(self.plan.is_some()) as u8,
            flight_s: self.flight_now(now),
            h_m: self.v.h_m.unwrap_or(f64::NAN),
            cycles: self.cycles,
            consumed_j: self.v.consumed_j,
        }
    }

    /// Is the session's flight-time limit reached?
    pub fn flight_done(&self, now: Instant) -> bool {
        self.opts
            .max_flight_s
            .map(|m| self.v.link_up && self.flight_now(now) >= m)
            .unwrap_or(false)
    }

    /// Close the session at wall time `now`.
    pub fn finish(mut self, now: Instant) -> Summary {
        let t = self.flight_now(now);
        if let Engagement::Engaged(tr) = &self.eng {
            self.engaged_total_s += (t - tr.since_s).max(0.0);
        }
        let mut s = std::mem::take(&mut self.summary);
        s.flight_s = t;
        s.engaged_s = self.engaged_total_s;
        let w = self.wind.estimate();
        s.wind = Some((w.v_ref_mps, w.exponent, w.confidence));
        s.sensing = Some(self.sensing_line());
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

/// Mean height of a plan's nodes, m.
fn plan_mean_h_m(p: &Plan) -> f64 {
    p.states.iter().map(|x| x.h_m).sum::<f64>() / p.states.len().max(1) as f64
}

/// The band of heights a plan flies, m (None for an empty or non-finite plan).
fn plan_band_m(p: &Plan) -> Option<(f64, f64)> {
    let lo = p.states.iter().map(|x| x.h_m).fold(f64::INFINITY, f64::min);
    let hi = p
        .states
        .iter()
        .map(|x| x.h_m)
        .fold(f64::NEG_INFINITY, f64::max);
    (lo.is_finite() && hi.is_finite() && hi > lo).then_some((lo, hi))
}

/// `DS_WMOD`: 0 not identified now (the last identified or the configured shape), 1 a
/// fitted power law, 2 a fitted log law (flown as its power-law equivalent over the band).
fn wind_model_code(w: &profile_fit::WindEstimate) -> u8 {
    match (w.fitted_exponent, w.model) {
        (false, _) => 0,
        (true, FittedModel::PowerLaw) => 1,
        (true, FittedModel::Log { .. }) => 2,
    }
}
