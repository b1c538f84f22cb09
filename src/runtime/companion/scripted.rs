//! Scripted message sequences through the core, without sockets: every disengage trigger,
//! the end of a recovery, no re-engage during a recovery, refused inputs and parameters.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use super::engagement::{Engagement, Wait};
use super::params::Param;
use super::plan::{steady_circle, Plan};
use super::planner::PlanOutcome;
use super::{Companion, Options, PLANE_MODE_GUIDED, PLANE_MODE_LOITER};
use crate::physics::dynamics::{Aircraft, FlightModel};
use crate::physics::wind::{WindField, WindProfile};
use mavlink::dialects::ardupilotmega as apm;
use mavlink::MavHeader;
use std::time::{Duration, Instant};

/// The autopilot side of a script: its clock, its state, and the core under test.
pub struct Script {
    /// The core.
    pub core: Companion,
    t0: Instant,
    /// Flight time, s (the script runs the autopilot's clock at the wall clock's rate).
    pub t_s: f64,
    /// Mode in the heartbeats.
    pub mode: u32,
    /// Height, m.
    pub h_m: f64,
    /// Climb rate, m/s.
    pub climb_mps: f64,
    /// Airspeed, m/s.
    pub airspeed_mps: f64,
    /// Yaw, rad.
    pub yaw_rad: f64,
    /// Everything the core sent.
    pub sent: Vec<apm::MavMessage>,
    /// Plan requests the core made.
    pub requests: Vec<super::planner::PlanRequest>,
    /// The autopilot's parameters it answers PARAM_REQUEST_READ for.
    pub ap_params: Vec<(&'static str, f32)>,
    /// Send VFR_HUD.
    pub with_airspeed: bool,
    /// WIND period, s.
    pub wind_every_s: f64,
    /// With a downward rangefinder: the ground's height above home under it, m.
    pub ground_m: Option<f64>,
}

/// ArduPlane 4.7's limits under their current names.
pub const ARDUPLANE_LIMITS: [(&str, f32); 6] = [
    ("ROLL_LIMIT_DEG", 60.0),
    ("PTCH_LIM_MAX_DEG", 45.0),
    ("PTCH_LIM_MIN_DEG", -45.0),
    ("AIRSPEED_MIN", 7.8),
    ("AIRSPEED_CRUISE", 12.0),
    ("THR_MAX", 100.0),
];

const AP: MavHeader = MavHeader {
    system_id: 1,
    component_id: 1,
    sequence: 0,
};

const GCS: MavHeader = MavHeader {
    system_id: 255,
    component_id: 190,
    sequence: 0,
};

/// Options of a scripted core: the shipped settings without the profile survey (the
/// scripts fly one height; [`options_with_survey`] keeps it), `--engage`.
pub fn options() -> Options {
    let mut o = options_with_survey();
    o.config.survey.enabled = false;
    o
}

/// Options of a scripted core: the shipped settings, `--engage`.
pub fn options_with_survey() -> Options {
    Options {
        connect: String::new(),
        aircraft: crate::config::aircraft::load_or_default(None).unwrap(),
        config: crate::config::companion::load_or_default(None).unwrap(),
        tlog_dir: None,
        engage: true,
        signing: None,
        max_wall_s: None,
        max_flight_s: None,
        plan_cache: None,
        status_every_s: None,
    }
}

/// A level circle at 12 m/s and 20 m to fly, labelled with an average net power far above
/// (`gain_w > 0`) or far below (`gain_w <= 0`) any loiter's, and `gain_w` above its no-wind
/// comparison: the scripts test the state machine, not the figures.
pub fn circle_plan(gain_w: f64) -> Plan {
    let model = FlightModel::new(Aircraft::paper(), WindField::new(WindProfile::PAPER));
    let mut p = steady_circle(&model, 12.0, 20.0, 0.4, 40);
    p.avg_net_power_w = if gain_w > 0.0 { 500.0 } else { -500.0 };
    p.no_wind_power_w = Some(p.avg_net_power_w - gain_w);
    p
}

impl Script {
    /// A core with the shipped settings and `--engage`.
    pub fn new() -> Script {
        Script::with(options())
    }

    /// A core with these options.
    pub fn with(opts: Options) -> Script {
        let t0 = Instant::now();
        let (core, _) = Companion::new(opts, t0);
        Script {
            core,
            t0,
            t_s: 0.0,
            mode: PLANE_MODE_GUIDED,
            h_m: 20.0,
            climb_mps: 0.0,
            airspeed_mps: 12.0,
            yaw_rad: 1.0,
            sent: Vec::new(),
            requests: Vec::new(),
            ap_params: ARDUPLANE_LIMITS.to_vec(),
            with_airspeed: true,
            wind_every_s: 0.1,
            ground_m: None,
        }
    }

    /// Wall time now.
    pub fn now(&self) -> Instant {
        self.t0 + Duration::from_secs_f64(self.t_s)
    }

    fn boot_ms(&self) -> u32 {
        (self.t_s * 1e3) as u32
    }

    /// Deliver one message from `from`.
    pub fn send_from(&mut self, from: MavHeader, msg: apm::MavMessage) {
        let now = self.now();
        self.core.on_message(&from, &msg, now);
        self.drain();
    }

    /// Deliver one message from the autopilot.
    pub fn send(&mut self, msg: apm::MavMessage) {
        self.send_from(AP, msg)
    }

    fn drain(&mut self) {
        let out = self.core.take_outbox();
        let asked: Vec<String> = out
            .iter()
            .filter_map(|m| match m {
                apm::MavMessage::PARAM_REQUEST_READ(r) if r.target_component == 1 => {
                    r.param_id.to_str().ok().map(|s| s.to_string())
                }
                _ => None,
            })
            .collect();
        self.sent.extend(out);
        for name in asked {
            if let Some(&(n, v)) = self.ap_params.iter().find(|(n, _)| *n == name) {
                self.send(apm::MavMessage::PARAM_VALUE(apm::PARAM_VALUE_DATA {
                    param_value: v,
                    param_count: 100,
                    param_index: 0,
                    param_id: n.into(),
                    param_type: apm::MavParamType::MAV_PARAM_TYPE_REAL32,
                }));
            }
        }
    }

    /// The autopilot's heartbeat in the current mode.
    pub fn heartbeat(&mut self) {
        let mode = self.mode;
        self.send(apm::MavMessage::HEARTBEAT(apm::HEARTBEAT_DATA {
            custom_mode: mode,
            mavtype: apm::MavType::MAV_TYPE_FIXED_WING,
            autopilot: apm::MavAutopilot::MAV_AUTOPILOT_ARDUPILOTMEGA,
            base_mode: apm::MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
                | apm::MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED,
            system_status: apm::MavState::MAV_STATE_ACTIVE,
            mavlink_version: 3,
        }));
    }

    /// The scripted wind at height `h_m`: eq. 1 with the paper's V_R 8 m/s, H_R 20 m, p 0.25,
    /// from the north, m/s.
    pub fn wind_mps(h_m: f64) -> f64 {
        8.0 * (h_m.max(1.0) / 20.0).powf(0.25)
    }

    /// Position, airspeed and attitude (the state streams), in that order. The ground
    /// velocity is the air velocity (the airspeed along the attitude, roll 0.3, pitch 0.05, at
    /// the angle of attack of the climb rate) plus the scripted wind, so the companion's wind
    /// triangle measures that wind.
    pub fn state(&mut self) {
        let ms = self.boot_ms();
        use super::wind_estimate::{air_velocity_ned, alpha_from_vertical_rad, tas_from_eas_mps};
        // The airspeed is the equivalent one at the altitude, the angle of attack the one
        // that gives the climb rate with no vertical wind.
        let tas = tas_from_eas_mps(self.airspeed_mps, self.h_m);
        let alpha = alpha_from_vertical_rad(tas, 0.3, 0.05, -self.climb_mps);
        let va = air_velocity_ned(tas, 0.3, 0.05, self.yaw_rad, alpha);
        let vg = [va[0] - Self::wind_mps(self.h_m), va[1]];
        self.send(apm::MavMessage::GLOBAL_POSITION_INT(
            apm::GLOBAL_POSITION_INT_DATA {
                time_boot_ms: ms,
                lat: 450_000_000,
                lon: 10_000_000,
                relative_alt: (self.h_m * 1e3) as i32,
                alt: (self.h_m * 1e3) as i32,
                vx: (vg[0] * 100.0) as i16,
                vy: (vg[1] * 100.0) as i16,
                vz: (-self.climb_mps * 100.0) as i16,
                ..apm::GLOBAL_POSITION_INT_DATA::DEFAULT
            },
        ));
        if self.with_airspeed {
            self.send(apm::MavMessage::VFR_HUD(apm::VFR_HUD_DATA {
                airspeed: self.airspeed_mps as f32,
                ..apm::VFR_HUD_DATA::DEFAULT
            }));
        }
        if let Some(g) = self.ground_m {
            // Slant range along the body's down axis at roll 0.3, pitch 0.05.
            let d = (self.h_m - g) / (0.3f64.cos() * 0.05f64.cos());
            self.send(apm::MavMessage::DISTANCE_SENSOR(
                apm::DISTANCE_SENSOR_DATA {
                    time_boot_ms: ms,
                    min_distance: 20,
                    max_distance: 4000,
                    current_distance: (d * 100.0).round() as u16,
                    orientation: apm::MavSensorOrientation::MAV_SENSOR_ROTATION_PITCH_270,
                    ..apm::DISTANCE_SENSOR_DATA::DEFAULT
                },
            ));
        }
        self.send(apm::MavMessage::ATTITUDE(apm::ATTITUDE_DATA {
            time_boot_ms: ms,
            roll: 0.3,
            pitch: 0.05,
            yaw: self.yaw_rad as f32,
            ..apm::ATTITUDE_DATA::DEFAULT
        }));
    }

    /// One BATTERY_STATUS of instance `id` (0: the battery, 1: an MPPT's panel input).
    pub fn battery(&mut self, id: u8) {
        let mut v = [u16::MAX; 10];
        v[0] = 12_000;
        self.send(apm::MavMessage::BATTERY_STATUS(apm::BATTERY_STATUS_DATA {
            id,
            voltages: v,
            current_battery: 150,
            battery_remaining: 80,
            ..apm::BATTERY_STATUS_DATA::DEFAULT
        }));
    }

    /// One clock tick of the core (plan requests are dropped: plans come from
    /// [`Script::plan`]).
    pub fn tick(&mut self) {
        let now = self.now();
        if let Some(r) = self.core.on_tick(now, Some(now)) {
            self.requests.push(r);
        }
        self.drain();
    }

    /// Advance the flight time by `dt_s` with state messages and a tick every 40 ms (the
    /// heading turning with the circle) and a heartbeat every second.
    pub fn fly(&mut self, dt_s: f64) {
        let end = self.t_s + dt_s;
        let mut next_hb = self.t_s;
        let mut next_wind = self.t_s;
        let mut next_time = self.t_s;
        while self.t_s < end {
            self.t_s += 0.04;
            if self.t_s >= next_wind {
                next_wind += self.wind_every_s;
                self.send(apm::MavMessage::WIND(apm::WIND_DATA {
                    direction: 0.0,
                    speed: Self::wind_mps(self.h_m) as f32,
                    speed_z: 0.0,
                }));
            }
            if self.t_s >= next_time {
                next_time += 0.5;
                let ms = self.boot_ms();
                // 2026-06-30 18:00 UTC plus the flight time.
                let unix_us = 1_782_842_400_000_000u64 + (self.t_s * 1e6) as u64;
                self.send(apm::MavMessage::SYSTEM_TIME(apm::SYSTEM_TIME_DATA {
                    time_unix_usec: unix_us,
                    time_boot_ms: ms,
                }));
            }
            self.h_m += self.climb_mps * 0.04;
            self.yaw_rad = (self.yaw_rad + 0.04 * 0.4).rem_euclid(std::f64::consts::TAU);
            if self.t_s >= next_hb {
                self.heartbeat();
                next_hb += 1.0;
            }
            self.state();
            self.tick();
        }
    }

    /// Hand the core a finished solve.
    pub fn plan(&mut self, p: Plan) {
        self.hand(p, None);
    }

    /// Hand the core a finished solve that also carries its cycle as the next warm start
    /// (as the planner's outcomes do), so that the core's next request is a warm re-plan.
    pub fn plan_with_warm(&mut self, p: Plan) {
        let warm = super::planner::Warm::from_record(super::planner::WarmRecord {
            tf_s: p.tf_s,
            t_s: p.t_s.clone(),
            states: p.states.clone(),
            controls: p.controls.clone(),
            turn_sign: p.turn_sign,
            multipliers: Default::default(),
            avg_net_power_w: p.avg_net_power_w,
        });
        assert!(warm.is_some(), "a circle plan is a consistent warm start");
        self.hand(p, warm);
    }

    fn hand(&mut self, p: Plan, warm: Option<super::planner::Warm>) {
        let nw = p.no_wind_power_w;
        let out = PlanOutcome {
            plan: Some(p),
            no_wind_power_w: nw,
            message: String::new(),
            solve_ms: 1.0,
            warm,
            warm_no_wind: None,
        };
        let now = self.now();
        self.core.on_plan(out, now);
        self.drain();
    }

    /// Link up in GUIDED, a gaining plan, state at the join point: engaged.
    pub fn engaged() -> Script {
        let mut s = Script::new();
        s.heartbeat();
        s.fly(2.5);
        s.plan(circle_plan(5.0));
        s.fly(0.5);
        assert!(s.core.engaged(), "{:?}", s.core.engagement());
        s
    }

    /// Link up in GUIDED at 40 m with the survey enabled and a gaining plan made with the
    /// configured shape, flown at one height long enough for the strength to settle.
    pub fn loitering_with_survey() -> Script {
        let mut s = Script::with(options_with_survey());
        s.h_m = 40.0;
        s.heartbeat();
        s.fly(2.5);
        s.plan(circle_plan(5.0));
        s.fly(5.0);
        s
    }

    /// Link up in GUIDED with a gaining plan, flown for `dt_s`: engaged or refused.
    pub fn ready(mut self, dt_s: f64) -> Script {
        self.heartbeat();
        self.fly(2.5);
        self.plan(circle_plan(5.0));
        self.fly(dt_s);
        self
    }

    /// STATUSTEXTs sent so far.
    pub fn texts(&self) -> Vec<String> {
        self.sent
            .iter()
            .filter_map(|m| match m {
                apm::MavMessage::STATUSTEXT(t) => Some(t.text.to_str().unwrap_or("").to_string()),
                _ => None,
            })
            .collect()
    }

    /// Attitude targets sent so far.
    pub fn setpoints(&self) -> usize {
        self.sent
            .iter()
            .filter(|m| matches!(m, apm::MavMessage::SET_ATTITUDE_TARGET(_)))
            .count()
    }

    /// Forget what was sent.
    pub fn clear(&mut self) {
        self.sent.clear();
    }

    /// A PARAM_SET from a ground station to the companion.
    pub fn param_set(&mut self, name: &str, value: f32) {
        self.send_from(
            GCS,
            apm::MavMessage::PARAM_SET(apm::PARAM_SET_DATA {
                param_value: value,
                target_system: 1,
                target_component: 191,
                param_id: name.into(),
                param_type: apm::MavParamType::MAV_PARAM_TYPE_REAL32,
            }),
        );
    }

    /// PARAM_VALUEs sent for `name`.
    pub fn param_values(&self, name: &str) -> Vec<f32> {
        self.sent
            .iter()
            .filter_map(|m| match m {
                apm::MavMessage::PARAM_VALUE(p) if p.param_id.to_str().ok() == Some(name) => {
                    Some(p.param_value)
                }
                _ => None,
            })
            .collect()
    }
}

fn recovering(s: &Script) -> bool {
    matches!(s.core.engagement(), Engagement::Recovering(_))
}

#[test]
fn a_mode_change_disengages_at_once_without_a_recovery() {
    let mut s = Script::engaged();
    s.clear();
    s.mode = PLANE_MODE_LOITER;
    s.heartbeat();
    assert!(!s.core.engaged());
    assert!(
        s.texts().iter().any(|t| t == "DS off: mode LOITER"),
        "{:?}",
        s.texts()
    );
    // Out of GUIDED the autopilot flies its own loiter: no recovery targets.
    s.clear();
    s.fly(1.0);
    assert_eq!(s.setpoints(), 0);
    assert_eq!(s.core.describe(), "ready: waiting for GUIDED (now LOITER)");
}

#[test]
fn ds_enable_zero_disengages_and_recovers_in_guided() {
    let mut s = Script::engaged();
    s.param_set("DS_ENABLE", 0.0);
    assert!(recovering(&s), "{:?}", s.core.engagement());
    assert!(s.texts().iter().any(|t| t == "DS off: DS_ENABLE=0"));
    assert_eq!(s.param_values("DS_ENABLE"), vec![0.0]);
    s.fly(6.0);
    assert!(!s.core.engaged(), "re-engaged with DS_ENABLE = 0");
    assert!(matches!(
        s.core.engagement(),
        Engagement::Standby(Wait::Enable)
    ));
}

#[test]
fn heartbeat_loss_disengages() {
    let mut s = Script::engaged();
    // Attitude keeps coming, heartbeats and every other frame stop for 4 s.
    s.t_s += 4.0;
    let now = s.now();
    let _ = s.core.on_tick(now, Some(now - Duration::from_secs(4)));
    s.drain();
    assert_eq!(s.core.engagement(), &Engagement::NoLink);
    assert!(s
        .texts()
        .iter()
        .any(|t| t == "DS off: autopilot heartbeat lost"));
}

#[test]
fn low_height_disengages_into_a_recovery_that_ends_once_clear_and_climbing() {
    let mut s = Script::engaged();
    let floor = s.core.params().floor_m();
    s.h_m = floor - 0.2;
    s.climb_mps = 0.0;
    s.clear();
    s.state();
    assert!(recovering(&s));
    assert!(s.texts().iter().any(|t| t.starts_with("DS off: height")));
    // Recovery targets: wings level, full throttle.
    s.clear();
    s.fly(0.2);
    let rec: Vec<_> = s
        .sent
        .iter()
        .filter_map(|m| match m {
            apm::MavMessage::SET_ATTITUDE_TARGET(a) => Some(a.thrust),
            _ => None,
        })
        .collect();
    assert!(!rec.is_empty() && rec.iter().all(|&t| t == 1.0), "{rec:?}");
    // Climbing back to 20 m: the recovery ends with a STATUSTEXT, then it may engage again.
    s.h_m = 20.0;
    s.climb_mps = 1.0;
    s.fly(1.0);
    assert!(
        s.texts().iter().any(|t| t.starts_with("DS recovered")),
        "{:?}",
        s.texts()
    );
    s.climb_mps = 0.0;
    s.fly(0.5);
    assert!(s.core.engaged(), "{:?}", s.core.engagement());
    assert_eq!(s.core.summary().recoveries, 1);
}

#[test]
fn no_re_engage_while_a_recovery_runs() {
    let mut s = Script::engaged();
    s.h_m = 0.5;
    s.state();
    assert!(recovering(&s));
    // Back at the join point at once, but still descending: no engagement until the
    // recovery has ended (clear of the floor and climbing, at least its minimum time).
    s.h_m = 20.0;
    s.climb_mps = -0.5;
    s.clear();
    s.fly(super::RECOVERY_MAX_S - 0.2);
    assert!(recovering(&s), "{:?}", s.core.engagement());
    assert!(!s.texts().iter().any(|t| t.starts_with("DS engaged")));
    // Its longest duration: then it ends whatever the climb.
    s.fly(0.5);
    assert!(!recovering(&s));
    assert!(s.texts().iter().any(|t| t.starts_with("DS recovered")));
}

#[test]
fn a_dive_whose_pull_out_would_reach_the_floor_disengages_above_it() {
    let mut s = Script::engaged();
    let floor = s.core.params().floor_m();
    s.h_m = floor + 2.0;
    s.climb_mps = -8.0;
    let m = crate::runtime::companion::tracker::Measured {
        airspeed_mps: s.airspeed_mps,
        rho_kg_m3: crate::physics::constants::RHO_SEA_LEVEL_KG_M3,
        yaw_rad: s.yaw_rad,
        h_m: s.h_m,
        climb_mps: s.climb_mps,
        roll_rad: 0.3,
    };
    let ac = options().aircraft.aircraft();
    let po = super::tracker::pull_out_height_m(&ac, 9.80665, 0.25, &m);
    assert!(
        po < floor,
        "scenario: pull-out {po} above the floor {floor}"
    );
    let clearance0 = s.requests.last().map(|r| r.h_clearance_m);
    s.state();
    assert!(recovering(&s));
    assert!(
        s.texts().iter().any(|t| t.contains("pull-out")),
        "{:?}",
        s.texts()
    );
    // The cycle is planned higher: the next request's clearance carries the lift (the
    // shortfall of the core's predicted pull-out, through the measured response, plus a
    // metre).
    let lift = s.core.pull_out_lift_now(s.core.flight_now(s.now()));
    assert!(
        lift > super::policy::PULL_OUT_LIFT_STEP_M && lift <= super::policy::PULL_OUT_LIFT_MAX_M,
        "{lift}"
    );
    s.requests.clear();
    s.fly(6.0);
    let r = s.requests.last().expect("a re-plan for the lift");
    if let Some(c0) = clearance0 {
        assert!(
            r.h_clearance_m >= c0 + lift - 0.05,
            "{} vs {c0} + {lift}",
            r.h_clearance_m
        );
    }
}

#[test]
fn a_plan_that_gains_nothing_disengages_and_stays_off() {
    let mut s = Script::engaged();
    s.plan(circle_plan(-1.0));
    assert!(recovering(&s));
    assert!(s.texts().iter().any(|t| t == "DS off: DS gains nothing"));
    s.fly(6.0);
    assert!(matches!(
        s.core.engagement(),
        Engagement::Standby(Wait::NoGain(_))
    ));
    assert!(
        s.core.describe().starts_with("no gain: "),
        "{}",
        s.core.describe()
    );
}

#[test]
fn a_warm_re_plan_that_gains_nothing_is_checked_by_a_full_search_before_disengaging() {
    let mut s = Script::engaged();
    assert!(s
        .requests
        .first()
        .is_some_and(|r| r.full_search || r.warm.is_none()));
    // A gaining re-plan that leaves its cycle as the next warm start.
    s.plan_with_warm(circle_plan(5.0));
    assert!(s.core.engaged());
    // Past the 30 s after the first plan's full search, the next re-plan (here for a
    // setting) starts warm.
    s.fly(30.0);
    assert!(s.core.engaged(), "{:?}", s.core.engagement());
    if !s.requests.is_empty() {
        // A re-plan asked for meanwhile: answered, so the planner is free again.
        s.plan_with_warm(circle_plan(5.0));
    }
    s.requests.clear();
    s.param_set("DS_RP_VR", 0.5);
    s.fly(6.0);
    let warm_req = s.requests.last().expect("a re-plan was requested");
    assert!(warm_req.warm.is_some() && !warm_req.full_search);
    // It gains nothing: the companion stays engaged and asks for a full search.
    s.clear();
    s.requests.clear();
    s.plan_with_warm(circle_plan(-1.0));
    assert!(s.core.engaged(), "{:?}", s.core.engagement());
    assert!(
        s.texts().iter().any(|t| t.ends_with("full search")),
        "{:?}",
        s.texts()
    );
    s.fly(6.0);
    let full_req = s.requests.last().expect("the full search was requested");
    assert!(full_req.full_search && full_req.warm.is_some());
    // The full search confirms it: now the companion disengages and stays off.
    s.plan_with_warm(circle_plan(-1.0));
    assert!(recovering(&s));
    assert!(s.texts().iter().any(|t| t == "DS off: DS gains nothing"));
    // The warm re-plans that follow do not ask again at once (at most every 30 s).
    s.requests.clear();
    s.fly(6.0);
    s.plan_with_warm(circle_plan(-1.0));
    s.fly(6.0);
    assert!(
        s.requests.iter().all(|r| !r.full_search),
        "{:?}",
        s.requests.len()
    );
}

#[test]
fn non_finite_attitude_is_refused_and_sends_no_setpoint() {
    let mut s = Script::engaged();
    let before = s.core.summary().rejected_values;
    s.clear();
    s.send(apm::MavMessage::ATTITUDE(apm::ATTITUDE_DATA {
        time_boot_ms: (s.t_s * 1e3) as u32,
        roll: f32::NAN,
        pitch: 0.0,
        yaw: 1.0,
        ..apm::ATTITUDE_DATA::DEFAULT
    }));
    assert_eq!(s.setpoints(), 0);
    assert_eq!(s.core.summary().rejected_values, before + 1);
    assert!(s.core.engaged());
    // An airspeed out of range leaves the last good one.
    s.send(apm::MavMessage::VFR_HUD(apm::VFR_HUD_DATA {
        airspeed: f32::INFINITY,
        ..apm::VFR_HUD_DATA::DEFAULT
    }));
    assert_eq!(s.core.vehicle().airspeed_mps, Some(12.0));
}

#[test]
fn parameter_sets_are_range_checked_and_always_answered() {
    let mut s = Script::new();
    s.heartbeat();
    let h0 = s.core.params().get(Param::HMin);
    for bad in [f32::NAN, f32::INFINITY, 1e9, -3.0] {
        s.clear();
        s.param_set("DS_HMIN", bad);
        assert_eq!(s.core.params().get(Param::HMin), h0, "{bad} accepted");
        assert_eq!(s.param_values("DS_HMIN"), vec![h0 as f32], "{bad}: no ack");
        assert!(s.texts().iter().any(|t| t.starts_with("param refused")));
    }
    s.clear();
    s.param_set("DS_HMIN", 3.0);
    assert_eq!(s.core.params().get(Param::HMin), 3.0);
    assert_eq!(s.param_values("DS_HMIN"), vec![3.0]);
    assert!(s.texts().is_empty());
    s.clear();
    s.param_set("DS_NOSUCH", 1.0);
    assert!(s.texts().iter().any(|t| t.contains("unknown DS_NOSUCH")));
}

#[test]
fn the_console_says_what_it_waits_for() {
    let mut s = Script::new();
    assert!(s.core.describe().starts_with("no link"));
    s.mode = PLANE_MODE_LOITER;
    s.heartbeat();
    s.fly(0.2);
    assert_eq!(s.core.describe(), "idle: waiting for GUIDED (now LOITER)");
    s.plan(circle_plan(5.0));
    s.fly(0.2);
    assert_eq!(s.core.describe(), "ready: waiting for GUIDED (now LOITER)");
    s.mode = PLANE_MODE_GUIDED;
    s.h_m = 60.0;
    s.fly(3.1);
    assert!(
        s.core
            .describe()
            .starts_with("ready: approaching the join point"),
        "{}",
        s.core.describe()
    );
}

#[test]
fn no_airspeed_refuses_to_engage_and_says_why() {
    let mut s = Script::new();
    s.with_airspeed = false;
    let s = s.ready(8.0);
    assert!(!s.core.engaged());
    assert!(
        s.texts()
            .iter()
            .any(|t| t.starts_with("DS refused: airspeed")),
        "{:?}",
        s.texts()
    );
    assert!(
        s.core.describe().contains("airspeed"),
        "{}",
        s.core.describe()
    );
    assert_eq!(s.setpoints(), 0);
}

#[test]
fn a_stream_far_below_its_rate_refuses_to_engage() {
    let mut s = Script::new();
    // WIND requested at 10 Hz, arriving at 1 Hz.
    s.wind_every_s = 1.0;
    let s = s.ready(8.0);
    assert!(!s.core.engaged());
    assert!(
        s.texts()
            .iter()
            .any(|t| t.starts_with("DS refused: WIND rate")),
        "{:?}",
        s.texts()
    );
}

#[test]
fn unknown_autopilot_limits_refuse_to_engage() {
    let mut s = Script::new();
    s.ap_params.retain(|(n, _)| *n != "ROLL_LIMIT_DEG");
    let s = s.ready(8.0);
    assert!(!s.core.engaged());
    assert!(
        s.texts()
            .iter()
            .any(|t| t.starts_with("DS refused: roll limit")),
        "{:?}",
        s.texts()
    );
    // Both names were asked for, again and again.
    let asked = |name: &str| {
        s.sent
            .iter()
            .filter(|m| matches!(m, apm::MavMessage::PARAM_REQUEST_READ(r) if r.param_id.to_str().ok() == Some(name)))
            .count()
    };
    assert!(asked("ROLL_LIMIT_DEG") >= 2 && asked("LIM_ROLL_CD") >= 2);
}

#[test]
fn old_parameter_names_in_centidegrees_give_the_same_envelope() {
    let mut s = Script::new();
    s.ap_params = vec![
        ("LIM_ROLL_CD", 3000.0),
        ("LIM_PITCH_MAX", 2000.0),
        ("LIM_PITCH_MIN", -1500.0),
        ("ARSPD_FBW_MIN", 9.0),
        ("TRIM_ARSPD_CM", 1200.0),
    ];
    s.airspeed_mps = 12.0;
    let s = s.ready(1.0);
    let e = *s.core.envelope();
    assert_eq!(e.bank_max_deg, 30.0);
    assert_eq!((e.pitch_min_deg, e.pitch_max_deg), (-15.0, 20.0));
    assert_eq!(e.v_min_mps, 9.0);
    assert_eq!(e.v_cruise_mps, Some(12.0));
    assert!(s.core.engaged(), "{:?}", s.core.engagement());
}

#[test]
fn plans_and_setpoints_stay_inside_the_autopilot_limits() {
    let mut s = Script::new();
    s.ap_params = ARDUPLANE_LIMITS.to_vec();
    s.ap_params[0].1 = 20.0; // ROLL_LIMIT_DEG
    s.ap_params[2].1 = -5.0; // PTCH_LIM_MIN_DEG
    s.ap_params[5].1 = 40.0; // THR_MAX
    let mut s = s.ready(1.0);
    assert!(s.core.engaged());
    // Pulled below the plan's height: the tracker asks for more than the limits allow.
    s.h_m = 24.0;
    s.clear();
    s.fly(3.0);
    let mut n = 0;
    for m in &s.sent {
        if let apm::MavMessage::SET_ATTITUDE_TARGET(a) = m {
            let (r, p, _) = crate::runtime::mav::euler_from_quaternion(a.q).unwrap();
            assert!(r.abs() <= 20f64.to_radians() + 1e-4, "roll {r}");
            assert!(p >= (-5f64).to_radians() - 1e-4, "pitch {p}");
            assert!(a.thrust <= 0.4 + 1e-6, "thrust {}", a.thrust);
            n += 1;
        }
    }
    assert!(n > 10);
    // A plan request made now is for the aircraft inside those limits.
    s.param_set("DS_HMIN", 1.2);
    s.fly(6.0);
    let r = s.requests.last().expect("a plan request");
    assert!(r.aircraft.bank_max_deg <= 20.0);
    assert!(r.aircraft.thrust_max_n <= 0.4 * options().aircraft.thrust_max_n + 1e-9);
    assert!(s
        .core
        .summary()
        .events
        .iter()
        .any(|e| e.starts_with("envelope: bank 20 deg")));
}

#[test]
fn limits_are_read_again_before_engaging() {
    let mut s = Script::new();
    s.mode = PLANE_MODE_LOITER;
    let mut s = s.ready(super::limits::MAX_AGE_S + 5.0);
    assert!(!s.core.engaged());
    s.clear();
    s.mode = PLANE_MODE_GUIDED;
    s.fly(1.5);
    assert!(s.core.engaged(), "{:?}", s.core.engagement());
    let first_request = s
        .sent
        .iter()
        .position(|m| matches!(m, apm::MavMessage::PARAM_REQUEST_READ(_)));
    let engaged_at = s
        .sent
        .iter()
        .position(|m| matches!(m, apm::MavMessage::STATUSTEXT(t) if t.text.to_str().unwrap_or("").starts_with("DS engaged")));
    assert!(
        matches!((first_request, engaged_at), (Some(a), Some(b)) if a < b),
        "{first_request:?} {engaged_at:?}"
    );
}

#[test]
fn an_unidentified_profile_is_surveyed_in_guided_and_then_fitted() {
    use super::engagement::Survey;
    let mut s = Script::loitering_with_survey();
    // Loitered at one height: the shape is not identified and its confidence is low.
    let w = s.core.wind_estimate();
    assert!(!w.fitted_exponent && w.confidence < 0.5, "{w:?}");
    assert!(
        matches!(s.core.engagement(), Engagement::Survey(_)),
        "{:?} {:?}",
        s.core.engagement(),
        s.texts()
    );
    assert!(s.texts().iter().any(|t| t.starts_with("DS survey ")));
    // The aircraft follows the survey: down at 2 m/s toward the bottom, up at 1.5 m/s.
    let floor = s.core.floor_m();
    let (mut lo, mut hi, mut t) = (f64::INFINITY, f64::NEG_INFINITY, 0.0);
    let n0 = s.setpoints();
    while let Engagement::Survey(Survey { target_h_m, .. }) = *s.core.engagement() {
        s.climb_mps = if target_h_m < s.h_m - 0.5 { -2.0 } else { 1.5 };
        s.fly(0.2);
        lo = lo.min(s.h_m);
        hi = hi.max(s.h_m);
        t += 0.2;
        assert!(t < 200.0, "survey still running: {:?}", s.texts());
    }
    s.climb_mps = 0.0;
    assert!(
        s.texts().iter().any(|t| t.starts_with("DS survey done")),
        "{:?}",
        s.texts()
    );
    assert!(s.setpoints() > n0 + 100, "the survey streamed no targets");
    assert!(lo > floor, "surveyed down to {lo} m, floor {floor} m");
    assert!(hi - lo > 15.0, "band {lo}-{hi} m");
    // The survey identified the scripted shape (p = 0.25) with confidence.
    let w = s.core.wind_estimate();
    assert!(w.fitted_exponent && w.confidence >= 0.5, "{w:?}");
    assert!((w.exponent - 0.25).abs() < 0.03, "{w:?}");
    assert!((w.v_ref_mps - 8.0).abs() < 0.3, "{w:?}");
    // Not surveyed again while the shape stays identified.
    s.fly(5.0);
    assert!(!matches!(s.core.engagement(), Engagement::Survey(_)));
}

#[test]
fn a_survey_stops_when_the_pilot_leaves_guided() {
    let mut s = Script::loitering_with_survey();
    assert!(matches!(s.core.engagement(), Engagement::Survey(_)));
    s.mode = PLANE_MODE_LOITER;
    s.heartbeat();
    let n = s.setpoints();
    s.fly(1.0);
    assert_eq!(s.setpoints(), n, "targets after LOITER");
    assert!(
        s.texts()
            .iter()
            .any(|t| t.starts_with("DS survey stopped (mode LOITER)")),
        "{:?}",
        s.texts()
    );
}

#[test]
fn the_wind_comes_from_the_triangle_and_falls_back_to_the_autopilot_without_airspeed() {
    let mut s = Script::new();
    s.heartbeat();
    s.fly(3.0);
    assert!(s
        .texts()
        .iter()
        .any(|t| t == "DS wind source: measured GPS-air"));
    assert!(s
        .core
        .sensing_line()
        .starts_with("wind from measured GPS-air"));
    let w = s.core.wind_estimate();
    assert!((w.v_ref_mps - 8.0).abs() < 0.2, "{w:?}");
    s.with_airspeed = false;
    s.fly(3.0);
    assert!(
        s.texts()
            .iter()
            .any(|t| t == "DS wind source: autopilot WIND"),
        "{:?}",
        s.texts()
    );
}

#[test]
fn without_an_mppt_instance_the_sun_model_is_used_and_reported() {
    let mut s = Script::new();
    s.heartbeat();
    for _ in 0..16 {
        s.battery(0);
        s.fly(0.5);
    }
    assert!(
        s.texts()
            .iter()
            .any(|t| t == "DS solar: no MPPT BATTERY_STATUS, sun model"),
        "{:?}",
        s.texts()
    );
    let now = s.now();
    let solar = s
        .core
        .checks(now)
        .into_iter()
        .find(|c| c.name == "solar input")
        .unwrap();
    assert!(!solar.pass && !solar.required && solar.detail.starts_with("sun model"));
    assert!(s.core.sensing_line().contains("solar sun model"));
    s.battery(1);
    s.fly(0.1);
    assert!(s
        .texts()
        .iter()
        .any(|t| t == "DS solar: MPPT input measured"));
}

#[test]
fn a_valid_downward_rangefinder_gives_the_height_above_ground_and_a_smaller_floor_margin() {
    let mut s = Script::new();
    s.heartbeat();
    s.fly(2.0);
    // Baro: DS_HMIN 1 + 2 sigma of 1 m.
    assert!(
        (s.core.floor_m() - 3.0).abs() < 1e-9,
        "{}",
        s.core.floor_m()
    );
    // Ground 0.7 m above home under the aircraft.
    s.ground_m = Some(0.7);
    s.fly(6.0);
    assert!(s
        .texts()
        .iter()
        .any(|t| t.starts_with("DS height: rangefinder")));
    let h = s.core.vehicle().h_m.unwrap();
    assert!(
        (h - (s.h_m - 0.7)).abs() < 0.1,
        "h {h} m at {} m above home",
        s.h_m
    );
    let margin = s.core.margin_m();
    assert!(margin < 1.0, "margin {margin} m with a rangefinder");
    // The rangefinder stops: the autopilot's accuracy returns after its hold.
    s.ground_m = None;
    s.fly(10.0);
    assert!(s.core.margin_m() < 2.0, "{}", s.core.margin_m());
    s.fly(25.0);
    assert!(
        (s.core.margin_m() - 2.0).abs() < 1e-9,
        "{}",
        s.core.margin_m()
    );
}

#[test]
fn the_approach_never_targets_a_loiter_below_the_safe_join_height() {
    let mut s = Script::new();
    s.h_m = 60.0;
    s.heartbeat();
    s.fly(2.5);
    // A plan at 20 m whose mean is below the 12 m safe join height once lowered to 8 m.
    let mut p = circle_plan(5.0);
    for x in p.states.iter_mut() {
        x.h_m = 8.0;
    }
    s.plan(p);
    s.fly(3.0);
    let alts: Vec<f32> = s
        .sent
        .iter()
        .filter_map(|m| match m {
            apm::MavMessage::COMMAND_INT(c) if c.command == apm::MavCmd::MAV_CMD_DO_REPOSITION => {
                Some(c.z)
            }
            apm::MavMessage::COMMAND_LONG(c) if c.command == apm::MavCmd::MAV_CMD_DO_REPOSITION => {
                Some(c.param7)
            }
            _ => None,
        })
        .collect();
    assert!(!alts.is_empty(), "no approach: {:?}", s.texts());
    assert!(alts.iter().all(|a| *a >= 12.0), "{alts:?}");
}

/// The height offset of the reference while engaged.
fn join_offset(s: &Script) -> Option<f64> {
    match s.core.engagement() {
        Engagement::Engaged(tr) => Some(tr.h_offset_m),
        _ => None,
    }
}

#[test]
fn a_plan_below_the_approach_height_is_joined_from_above_and_descended_onto() {
    // A level cycle at 5 m: the approach's loiter is at the 12 m safe join height, so no
    // phase of the plan is ever within the 4 m join tolerance of the aircraft.
    let low_plan = || {
        let mut p = circle_plan(5.0);
        for x in p.states.iter_mut() {
            x.h_m = 5.0;
        }
        p
    };
    // The loiter's cruise speed, 5.5 m/s above the plan's: more energy, so it may join.
    let mut s = Script::new();
    s.h_m = 12.0;
    s.airspeed_mps = 17.5;
    s.heartbeat();
    s.fly(2.5);
    s.plan(low_plan());
    s.fly(0.5);
    let o = join_offset(&s).unwrap_or_else(|| panic!("{:?} {:?}", s.core.engagement(), s.texts()));
    assert!(o > 6.0 && o <= 7.0, "offset {o}");
    assert!(
        s.texts()
            .iter()
            .any(|t| t.starts_with("DS engaged") && t.ends_with("7m above")),
        "{:?}",
        s.texts()
    );
    // The reference descends at join_descent_mps (1 m/s) and stops on the plan.
    s.fly(3.0);
    let o3 = join_offset(&s).unwrap();
    assert!((o - o3 - 3.0).abs() < 0.2, "{o} -> {o3}");
    s.fly(6.0);
    assert_eq!(join_offset(&s), Some(0.0));

    // Disabled: such a plan waits for the join, as a plan the approach can reach does.
    let mut o = options();
    o.config.height.join_above_max_m = 0.0;
    let mut s = Script::with(o);
    s.h_m = 12.0;
    s.heartbeat();
    s.fly(2.5);
    s.plan(low_plan());
    s.fly(2.0);
    assert!(!s.core.engaged());
    assert!(
        s.core.describe().contains("plan 5.0"),
        "{}",
        s.core.describe()
    );
    // More than join_height_m + join_above_max_m (16 m) above the plan: not joined.
    let mut s = Script::new();
    s.h_m = 37.0;
    s.heartbeat();
    s.fly(2.5);
    s.plan(circle_plan(5.0));
    s.fly(2.0);
    assert!(!s.core.engaged(), "{:?}", s.core.engagement());
}
