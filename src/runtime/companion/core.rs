//! The companion's synchronous core: messages, clock ticks and plan outcomes in, queued
//! messages out. It never reads a clock: every entry point takes the wall time `now` as an
//! argument, and flight time is derived from the autopilot's `time_boot_ms`.

use super::engagement::{permission, Engagement, Recovery, Tracking, Wait};
use super::estimator::{self, SolarEstimator, WindEstimator, WindEstimatorSettings};
use super::output::{self, Target};
use super::params::{Param, Params};
use super::plan::Plan;
use super::planner::{self, PlanOutcome, PlanRequest, Warm};
use super::policy::{self, Conditions, Thresholds};
use super::tracker;
use super::vehicle::{Input, VehicleClock, VehicleState};
use super::{
    plane_mode_name, Options, Snapshot, Summary, ENGAGE_MARGIN_M, PLANE_MODE_GUIDED,
    RECOVERY_MAX_S, RECOVERY_MIN_S,
};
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
        self.push_attitude_target(roll, pitch, thrust, m.yaw_rad);
        self.summary.recovery_setpoints += 1;
    }

    fn push_attitude_target(&mut self, roll_rad: f64, pitch_rad: f64, thrust: f64, yaw_rad: f64) {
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
        match self.v.ingest(msg, t) {
            Input::None => {}
            Input::Attitude => self.step_control(now),
            Input::Position => self.check_height(now),
            Input::Wind {
                h_m,
                speed_mps,
                from_rad,
            } => {
                if self.wind.add(h_m, speed_mps, from_rad) {
                    self.on_wind_sample(now);
                } else {
                    self.reject(format_args!(
                        "WIND speed {speed_mps} direction {} at height {h_m} m",
                        from_rad.to_degrees()
                    ));
                }
            }
            Input::WindNed { h_m, n_mps, e_mps } => {
                if self.wind.add_ned(h_m, n_mps, e_mps) {
                    self.on_wind_sample(now);
                } else {
                    self.reject(format_args!("WIND_COV {n_mps} {e_mps} at height {h_m} m"));
                }
            }
            Input::Solar(p) => {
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

    fn on_heartbeat(&mut self, hb: &apm::HEARTBEAT_DATA, now: Instant) {
        let t = self.flight_now(now);
        self.v.last_hb_wall = Some(now);
        let mode = hb.custom_mode;
        let armed = hb
            .base_mode
            .contains(apm::MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED);
        if !self.v.link_up {
            self.v.link_up = true;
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
        let floor = self.params.floor_m();
        if let Some(h) = self.v.h_m {
            if h < floor {
                let t = self.flight_now(now);
                self.disengage(&format!("height {h:.1} m below {floor:.1} m"), t);
                return;
            }
        }
        // Predictive: a dive that could not be pulled out above the floor any more.
        if let Some(m) = self.v.measured() {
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
        let h = self.params.floor_m() + ENGAGE_MARGIN_M;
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
        let from = self.wind.estimate().from_rad;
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
        let sp = tracker::setpoint(
            plan,
            &ac,
            crate::physics::constants::G_MPS2,
            &gains,
            ph,
            from,
            &m,
        );
        tr.phase_s = Some(ph);
        tr.last_phase_flight_s = t;
        self.eng = Engagement::Engaged(tr);
        self.last_sp = Some(sp);
        self.push_attitude_target(sp.roll_rad, sp.pitch_rad, sp.thrust, m.yaw_rad);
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
            self.telemetry();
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
        for (n, v) in vals {
            let m = output::named_value(self.seq_boot_ms, n, v);
            self.outbox.push(m);
        }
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
            }
        });
        let current = Conditions {
            v_ref_mps: w.v_ref_mps,
            exponent: w.exponent,
            i1_w: i1,
            soc: self.v.soc,
        };
        let why = policy::replan_reason(
            planned.as_ref(),
            &current,
            self.force_replan,
            self.cycles - self.planner.cycles_at_plan,
            &self.thresholds(),
        )?;
        self.force_replan = false;
        let with_no_wind = self.planner.no_wind_w.is_none()
            || policy::sun_moved(self.planner.no_wind_i1, i1, self.params.get(Param::RpSun));
        self.planner.busy = true;
        self.planner.last_start_flight_s = Some(t);
        self.planner.cycles_at_plan = self.cycles;
        tracing::info!("re-plan: {why}");
        let env = &self.opts.config.envelope;
        let p = &self.opts.config.planner;
        Some(PlanRequest {
            aircraft: self.opts.aircraft.clone(),
            wind: w.field(),
            sun,
            attenuation: att,
            h_clearance_m: self.params.floor_m() + env.plan_clearance_m,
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
        })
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
                let min_gain = self.params.get(Param::GainMin);
                if gain.map(|g| g < min_gain).unwrap_or(true) {
                    self.disengage("DS gains nothing", t);
                    self.plan = None;
                    let why = format!(
                        "{} W < {min_gain:.1} W",
                        gain.map(|g| format!("{g:.1}")).unwrap_or("?".into())
                    );
                    self.status(
                        apm::MavSeverity::MAV_SEVERITY_NOTICE,
                        &format!("DS gains nothing: {why}"),
                    );
                    self.planner.no_gain = Some(why);
                    return;
                }
                self.planner.no_gain = None;
                let old_tf = self.plan.as_ref().map(|q| q.tf_s);
                let new_tf = p.tf_s;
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
            Engagement::NoLink | Engagement::Recovering(_) | Engagement::Survey(_) => return,
            Engagement::Standby(_) => {}
        }
        if let Some(why) = &self.planner.no_gain {
            self.eng = Engagement::Standby(Wait::NoGain(why.clone()));
            return;
        }
        if let Some(w) = perm {
            self.eng = Engagement::Standby(w);
            return;
        }
        let Some(plan) = self.plan.as_ref() else {
            self.eng = Engagement::Standby(Wait::Plan);
            return;
        };
        let Some(m) = self.v.measured() else {
            self.eng = Engagement::Standby(Wait::Input(self.missing_state()));
            return;
        };
        let env = &self.opts.config.envelope;
        // The margin on the predicted pull-out too, so a join is not undone by the height
        // guard's next check (engage, disengage, engage within milliseconds).
        if !self.clear_of_floor(&m) {
            let floor = self.params.floor_m() + ENGAGE_MARGIN_M;
            self.eng = Engagement::Standby(Wait::Envelope(format!(
                "h {:.1} m or its pull-out below {floor:.1} m",
                m.h_m
            )));
            return;
        }
        if m.airspeed_mps < env.v_min_mps || m.airspeed_mps > env.v_max_mps {
            self.eng = Engagement::Standby(Wait::Envelope(format!(
                "airspeed {:.1} m/s outside {:.1}..{:.1}",
                m.airspeed_mps, env.v_min_mps, env.v_max_mps
            )));
            return;
        }
        if let Err(why) = self.wind_ok() {
            self.eng = Engagement::Standby(Wait::Wind(why));
            return;
        }
        let from = self.wind.estimate().from_rad;
        let Some(ph) = tracker::join_phase(plan, &m, from, None) else {
            self.eng = Engagement::Standby(Wait::Join("heading outside the plan".into()));
            return;
        };
        let (xs, _) = plan.sample(ph);
        if (xs.h_m - m.h_m).abs() > env.join_height_m
            || (xs.v_mps - m.airspeed_mps).abs() > env.join_speed_mps
        {
            self.eng = Engagement::Standby(Wait::Join(format!(
                "h {:.1} m (plan {:.1}), airspeed {:.1} m/s (plan {:.1})",
                m.h_m, xs.h_m, m.airspeed_mps, xs.v_mps
            )));
            self.approach(now);
            return;
        }
        let tf = plan.tf_s;
        self.eng = Engagement::Engaged(Tracking::new(t));
        self.cycle_start_consumed_j = None;
        self.status(
            apm::MavSeverity::MAV_SEVERITY_NOTICE,
            &format!("DS engaged at phase {:.1}/{:.1}s h {:.1}m", ph, tf, m.h_m),
        );
        self.step_control(now);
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
        let h_mean = plan.states.iter().map(|x| x.h_m).sum::<f64>() / n;
        let v_mean = plan.states.iter().map(|x| x.v_mps).sum::<f64>() / n;
        let h_join = h_mean.max(self.params.floor_m() + 3.0);
        let radius = (v_mean * plan.tf_s / std::f64::consts::TAU).clamp(10.0, 500.0);
        // psi increasing is clockwise seen from above; DO_REPOSITION param4 != 0 is CCW.
        let ccw = plan.turn_sign < 0.0;
        self.next_reposition_s = t + 10.0;
        let m = output::reposition(self.target(), lat, lon, h_join, radius, ccw);
        self.outbox.push(m);
        tracing::info!("approach: guided loiter at {h_join:.1} m, radius {radius:.0} m");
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
