//! The vehicle on the wire: what ArduPlane sends and how it answers (sysid 1, compid 1,
//! MAVLink 2), routing between endpoints, the parameter table and the tlog.
//!
//! Stream rates and `GUID_TIMEOUT` are in simulated time: at `--speedup 100` a 10 Hz stream
//! is 1000 messages per wall second. What the messages report comes from [`Sensors`] (noise,
//! baro drift, the wind estimate, the rangefinder); the plant's truth is only in the summary.
//!
//! # Parameters
//! `GUID_TIMEOUT`, `SIM_WIND_*` (the simulated wind) and ArduPlane's limits as a companion
//! reads them: `ROLL_LIMIT_DEG`, `PTCH_LIM_MAX_DEG`, `PTCH_LIM_MIN_DEG`, `AIRSPEED_MIN`,
//! `AIRSPEED_CRUISE` (m/s) and `THR_MAX` (%), from the scenario's `[autopilot]` table
//! (ArduPlane's defaults 65, 25, -20, 10; the scenario's cruise speed and throttle limit).
//! Setting a limit changes what the autopilot enforces.

// Ground stations still send the deprecated SET_MODE message and
// MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES; ArduPlane answers them, so must we.
#![allow(deprecated)]

use crate::autopilot::{Autopilot, Circle};
use crate::link::Endpoint;
use crate::plant::Plant;
use crate::sensors::Sensors;
use dynsoar::physics::frames::wrap_pi;
use dynsoar::physics::wind::{WindField, WindProfile};
use dynsoar::runtime::mav::{
    self, battery_status_extension, charge_state, command_ack, encode_v2, encode_v2_extended,
    euler_from_quaternion, param_id_to_string, param_value, statustext, FrameResult, Msg,
    PlaneMode, AUTOPILOT_COMPID, VEHICLE_SYSID,
};
use dynsoar::runtime::tlog::TlogWriter;
use mavlink::dialects::ardupilotmega::{
    AttitudeTargetTypemask, GpsFixType, MavAutopilot, MavBatteryFunction, MavBatteryType, MavCmd,
    MavDistanceSensor, MavFrame, MavModeFlag, MavProtocolCapability, MavResult,
    MavSensorOrientation, MavSeverity, MavState, MavSysStatusSensor, MavType, ATTITUDE_DATA,
    AUTOPILOT_VERSION_DATA, BATTERY_STATUS_DATA, DISTANCE_SENSOR_DATA, GLOBAL_POSITION_INT_DATA,
    GPS_RAW_INT_DATA, HEARTBEAT_DATA, HOME_POSITION_DATA, MISSION_COUNT_DATA,
    REQUEST_DATA_STREAM_DATA, SYSTEM_TIME_DATA, SYS_STATUS_DATA, VFR_HUD_DATA, WIND_DATA,
};
use mavlink::Message;
use std::collections::BTreeMap;

/// Message ids of the streams.
pub mod ids {
    /// HEARTBEAT.
    pub const HEARTBEAT: u32 = 0;
    /// SYS_STATUS.
    pub const SYS_STATUS: u32 = 1;
    /// SYSTEM_TIME.
    pub const SYSTEM_TIME: u32 = 2;
    /// GPS_RAW_INT.
    pub const GPS_RAW_INT: u32 = 24;
    /// ATTITUDE.
    pub const ATTITUDE: u32 = 30;
    /// GLOBAL_POSITION_INT.
    pub const GLOBAL_POSITION_INT: u32 = 33;
    /// VFR_HUD.
    pub const VFR_HUD: u32 = 74;
    /// BATTERY_STATUS (both instances).
    pub const BATTERY_STATUS: u32 = 147;
    /// AUTOPILOT_VERSION (on request).
    pub const AUTOPILOT_VERSION: u32 = 148;
    /// WIND (ardupilotmega).
    pub const WIND: u32 = 168;
    /// DISTANCE_SENSOR (with a rangefinder only).
    pub const DISTANCE_SENSOR: u32 = 132;
    /// HOME_POSITION (on request).
    pub const HOME_POSITION: u32 = 242;
}

/// A current in the cA of BATTERY_STATUS / SYS_STATUS `current_battery`. `-1` there means
/// "not measured", so a measured -0.01 A (a battery charging at about 0.1 W) is sent as 0
/// instead, as the consumed energy's -1 is.
pub fn centiamps(amps: f64) -> i16 {
    let ca = (amps * 100.0).round().clamp(-32767.0, 32767.0) as i16;
    if ca == -1 {
        0
    } else {
        ca
    }
}

/// Default stream intervals, simulated s (ArduPlane-like).
pub const DEFAULT_STREAMS: [(u32, f64); 9] = [
    (ids::HEARTBEAT, 1.0),
    (ids::SYS_STATUS, 1.0),
    (ids::SYSTEM_TIME, 1.0),
    (ids::GPS_RAW_INT, 1.0),
    (ids::ATTITUDE, 0.1),
    (ids::GLOBAL_POSITION_INT, 0.2),
    (ids::VFR_HUD, 0.25),
    (ids::BATTERY_STATUS, 1.0),
    (ids::WIND, 1.0),
];

/// Messages that REQUEST_MESSAGE can produce.
const REQUESTABLE: [u32; 12] = [
    ids::DISTANCE_SENSOR,
    ids::HEARTBEAT,
    ids::SYS_STATUS,
    ids::SYSTEM_TIME,
    ids::GPS_RAW_INT,
    ids::ATTITUDE,
    ids::GLOBAL_POSITION_INT,
    ids::VFR_HUD,
    ids::BATTERY_STATUS,
    ids::AUTOPILOT_VERSION,
    ids::WIND,
    ids::HOME_POSITION,
];

/// How often the tlog is flushed, simulated s. Short enough that the buffer never fills
/// between flushes (so the file on disk ends on a whole record even if the process is
/// killed with SIGKILL, losing at most this much).
const TLOG_FLUSH_S: f64 = 0.1;

/// One endpoint's stream schedule: interval (s) and next due time (s).
#[derive(Debug, Clone, Default)]
pub struct Streams {
    /// `msg id -> (interval_s, next_due_s)`; absent = disabled.
    pub table: BTreeMap<u32, (f64, f64)>,
}

impl Streams {
    fn defaults(sensors: &Sensors) -> Streams {
        let mut table = BTreeMap::new();
        for (id, iv) in DEFAULT_STREAMS {
            table.insert(id, (iv, 0.0));
        }
        if let Some(r) = &sensors.cfg.rangefinder {
            table.insert(ids::DISTANCE_SENSOR, (r.interval_s, 0.0));
        }
        Streams { table }
    }
}

/// Counters of malformed or unexpected input.
#[derive(Debug, Clone, Copy, Default, serde::Serialize)]
pub struct InputCounters {
    /// Frames received with a valid CRC.
    pub frames_ok: u64,
    /// Frames with a known id and a bad CRC.
    pub bad_crc: u64,
    /// Frames with an id unknown to the dialect.
    pub unknown_msg: u64,
    /// Frames with a valid CRC whose payload does not decode.
    pub undecodable: u64,
    /// Bytes that were not part of any frame.
    pub junk_bytes: u64,
    /// Frames forwarded to other endpoints.
    pub forwarded: u64,
    /// PARAM_SET / PARAM_REQUEST_READ for unknown names or indices.
    pub unknown_params: u64,
    /// PARAM_SET values out of range (refused).
    pub bad_param_values: u64,
    /// Commands answered UNSUPPORTED.
    pub unsupported_commands: u64,
}

/// A `SIM_*` / `GUID_TIMEOUT` parameter.
#[derive(Debug, Clone, Copy)]
struct ParamDef {
    name: &'static str,
    min: f64,
    max: f64,
}

const PARAMS: [ParamDef; 12] = [
    ParamDef {
        name: "GUID_TIMEOUT",
        min: 0.1,
        max: 60.0,
    },
    ParamDef {
        name: "SIM_WIND_DIR",
        min: -360.0,
        max: 360.0,
    },
    ParamDef {
        name: "SIM_WIND_EXP",
        min: 0.01,
        max: 2.0,
    },
    ParamDef {
        name: "SIM_WIND_HREF",
        min: 0.5,
        max: 500.0,
    },
    ParamDef {
        name: "SIM_WIND_SPD",
        min: 0.0,
        max: 40.0,
    },
    ParamDef {
        name: "SIM_WIND_TURB",
        min: 0.0,
        max: 10.0,
    },
    ParamDef {
        name: "ROLL_LIMIT_DEG",
        min: 5.0,
        max: 89.0,
    },
    ParamDef {
        name: "PTCH_LIM_MAX_DEG",
        min: 0.0,
        max: 89.0,
    },
    ParamDef {
        name: "PTCH_LIM_MIN_DEG",
        min: -89.0,
        max: 0.0,
    },
    ParamDef {
        name: "AIRSPEED_MIN",
        min: 1.0,
        max: 100.0,
    },
    ParamDef {
        name: "AIRSPEED_CRUISE",
        min: 1.0,
        max: 100.0,
    },
    ParamDef {
        name: "THR_MAX",
        min: 0.0,
        max: 100.0,
    },
];

/// A MAVLink companion's message as the vehicle saw it pass (for the scenario runner):
/// a NAMED_VALUE_FLOAT (`name`, `value`) or a STATUSTEXT (`name` = `STATUSTEXT`, `text`).
#[derive(Debug, Clone, PartialEq)]
pub struct Observed {
    /// Simulated time, s.
    pub t_s: f64,
    /// NAMED_VALUE_FLOAT name, or `STATUSTEXT`.
    pub name: String,
    /// Value (NaN for a STATUSTEXT).
    pub value: f64,
    /// STATUSTEXT text (empty for a value).
    pub text: String,
}

/// The whole SITL: plant, autopilot, endpoints, log.
pub struct Sitl {
    /// The aircraft.
    pub plant: Plant,
    /// The autopilot.
    pub ap: Autopilot,
    /// What the autopilot measures.
    pub sensors: Sensors,
    /// Lowest true height since the start, m.
    pub min_h_m: f64,
    /// NAMED_VALUE_FLOAT values other systems sent (a companion's `DS_*` telemetry), kept
    /// only when [`Sitl::observe`] is set.
    pub observed: Vec<Observed>,
    /// Keep NAMED_VALUE_FLOAT values in [`Sitl::observed`].
    pub observe: bool,
    /// Whether the scenario's `guided_after_s` switch has happened.
    guided_switch_done: bool,
    /// Endpoints in command-line order.
    pub endpoints: Vec<Endpoint>,
    /// Stream schedules, one per endpoint.
    pub streams: Vec<Streams>,
    /// tlog of every message in and out.
    pub tlog: Option<TlogWriter>,
    /// Input counters.
    pub counters: InputCounters,
    /// Frames sent by the vehicle.
    pub frames_sent: u64,
    /// Outgoing sequence number per endpoint.
    seq: Vec<u8>,
    boot_unix_s: f64,
    ground_reported: bool,
    /// STATUSTEXTs sent (for the summary).
    pub statustexts: Vec<String>,
    tlog_flush_t: f64,
    /// Wind exponent kept for the `SIM_WIND_EXP` parameter when the profile is not a power law.
    wind_exp: f64,
    wind_href: f64,
}

impl Sitl {
    /// Assemble.
    pub fn new(
        plant: Plant,
        ap: Autopilot,
        sensors: Sensors,
        endpoints: Vec<Endpoint>,
        tlog: Option<TlogWriter>,
    ) -> Sitl {
        let streams = endpoints
            .iter()
            .map(|_| Streams::defaults(&sensors))
            .collect();
        let n_endpoints = endpoints.len();
        let (wind_exp, wind_href) = match plant.model.wind.profile {
            WindProfile::PowerLaw {
                exponent, h_ref_m, ..
            } => (exponent, h_ref_m),
            WindProfile::Log { h_ref_m, .. } => (0.25, h_ref_m),
            WindProfile::Calm => (0.25, 20.0),
        };
        let boot = plant.unix_s();
        let min_h_m = plant.state.h_m;
        Sitl {
            plant,
            ap,
            sensors,
            min_h_m,
            observed: Vec::new(),
            observe: false,
            guided_switch_done: false,
            endpoints,
            streams,
            tlog,
            counters: InputCounters::default(),
            frames_sent: 0,
            seq: vec![0; n_endpoints],
            boot_unix_s: boot,
            ground_reported: false,
            statustexts: Vec::new(),
            tlog_flush_t: 0.0,
            wind_exp,
            wind_href,
        }
    }

    /// One physics step with everything around it: read the endpoints, the scheduled
    /// switch to GUIDED, the autopilot, the plant, the sensors, then the streams.
    pub fn step(&mut self) {
        self.poll_inputs();
        if let Some(t) = self.ap.cfg.guided_after_s {
            if !self.guided_switch_done && self.plant.t_s + 1e-9 >= t {
                self.guided_switch_done = true;
                if self.ap.mode != PlaneMode::Guided {
                    self.ap.enter_mode(PlaneMode::Guided, &self.plant);
                    self.say(
                        MavSeverity::MAV_SEVERITY_INFO,
                        "dynsoar-sitl: switched to GUIDED (scheduled)",
                    );
                }
            }
        }
        let cmd = self.ap.update(&self.plant);
        self.plant.step(&cmd);
        self.sensors.step(&self.plant);
        self.after_step();
    }

    fn time_boot_ms(&self) -> u32 {
        ((self.plant.unix_s() - self.boot_unix_s) * 1000.0) as u32
    }

    fn sim_unix_us(&self) -> u64 {
        (self.plant.unix_s() * 1e6) as u64
    }

    /// Encode a message from the autopilot, log it, send it to the given endpoints.
    fn send_to(&mut self, targets: &[usize], msg: &Msg) {
        let net_w = self.plant.now.battery_net_w;
        self.send_frame_to(targets, |h| Self::encode(h, msg, net_w));
    }

    /// Send a frame built from the next header.
    fn send_frame_to(&mut self, targets: &[usize], build: impl Fn(mavlink::MavHeader) -> Vec<u8>) {
        // Each link has its own sequence (as ArduPilot's channels do), so a ground station
        // sees no gaps when another link asked for higher rates. The tlog gets one copy.
        self.frames_sent += 1;
        let t = self.plant.t_s;
        let mut logged = false;
        for &k in targets {
            let Some(seq) = self.seq.get_mut(k) else {
                continue;
            };
            let bytes = build(mav::header(VEHICLE_SYSID, AUTOPILOT_COMPID, *seq));
            *seq = seq.wrapping_add(1);
            if !logged {
                self.log(&bytes);
                logged = true;
            }
            if let Some(ep) = self.endpoints.get_mut(k) {
                ep.send(t, &bytes);
            }
        }
        if !logged {
            let bytes = build(mav::header(VEHICLE_SYSID, AUTOPILOT_COMPID, 0));
            self.log(&bytes);
        }
    }

    /// Encode (BATTERY_STATUS with its `charge_state` extension).
    fn encode(h: mavlink::MavHeader, msg: &Msg, battery_net_w: f64) -> Vec<u8> {
        match msg {
            Msg::BATTERY_STATUS(d) => {
                let cs = if d.id == 0 {
                    if battery_net_w > 0.0 && d.battery_remaining < 100 {
                        charge_state::CHARGING
                    } else if d.battery_remaining <= 10 {
                        charge_state::CRITICAL
                    } else if d.battery_remaining <= 20 {
                        charge_state::LOW
                    } else {
                        charge_state::OK
                    }
                } else {
                    charge_state::OK
                };
                encode_v2_extended(h, d, &battery_status_extension(0, cs))
            }
            _ => encode_v2(h, msg),
        }
    }

    fn send_all(&mut self, msg: &Msg) {
        let all: Vec<usize> = (0..self.endpoints.len()).collect();
        self.send_to(&all, msg);
    }

    fn log(&mut self, bytes: &[u8]) {
        let ts = self.sim_unix_us();
        if let Some(w) = self.tlog.as_mut() {
            if w.write_frame(ts, bytes).is_err() {
                eprintln!("dynsoar-sitl: tlog write failed; logging stopped");
                self.tlog = None;
            }
        }
    }

    /// A STATUSTEXT to every endpoint.
    pub fn say(&mut self, severity: MavSeverity, text: &str) {
        self.statustexts.push(text.to_string());
        self.send_all(&statustext(severity, text));
    }

    // ----- building messages -----

    fn heartbeat(&self) -> Msg {
        let mut base = MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
            | MavModeFlag::MAV_MODE_FLAG_STABILIZE_ENABLED;
        if self.ap.armed {
            base |= MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED;
        }
        if matches!(
            self.ap.mode,
            PlaneMode::Guided | PlaneMode::Auto | PlaneMode::Rtl | PlaneMode::Loiter
        ) {
            base |=
                MavModeFlag::MAV_MODE_FLAG_GUIDED_ENABLED | MavModeFlag::MAV_MODE_FLAG_AUTO_ENABLED;
        }
        let status = if self.plant.ground.is_some() {
            MavState::MAV_STATE_CRITICAL
        } else {
            MavState::MAV_STATE_ACTIVE
        };
        Msg::HEARTBEAT(HEARTBEAT_DATA {
            custom_mode: self.ap.mode.number(),
            mavtype: MavType::MAV_TYPE_FIXED_WING,
            autopilot: MavAutopilot::MAV_AUTOPILOT_ARDUPILOTMEGA,
            base_mode: base,
            system_status: status,
            mavlink_version: 3,
        })
    }

    fn battery_msgs(&self) -> [Msg; 2] {
        let p = &self.plant;
        let v = p.battery_voltage_v();
        let cur_a = if v > 0.0 {
            -p.now.battery_net_w / v
        } else {
            0.0
        };
        let mut volts = [u16::MAX; 10];
        volts[0] = (v * 1000.0).clamp(0.0, 65534.0) as u16;
        let consumed_j = p.battery_start_j - p.battery.energy_j;
        let mut hj = (consumed_j / 100.0).round() as i32;
        if hj == -1 {
            hj = 0;
        }
        let remaining = (p.battery.soc() * 100.0).round().clamp(0.0, 100.0) as i8;
        let batt = BATTERY_STATUS_DATA {
            current_consumed: (p.charge_drawn_c / 3.6).round() as i32,
            energy_consumed: hj,
            temperature: i16::MAX,
            voltages: volts,
            current_battery: centiamps(cur_a),
            id: 0,
            battery_function: MavBatteryFunction::MAV_BATTERY_FUNCTION_ALL,
            mavtype: MavBatteryType::MAV_BATTERY_TYPE_LION,
            battery_remaining: remaining,
        };
        let pv = p.panel_v;
        let mut pvolts = [u16::MAX; 10];
        pvolts[0] = (pv * 1000.0).clamp(0.0, 65534.0) as u16;
        let panel = BATTERY_STATUS_DATA {
            current_consumed: -1,
            energy_consumed: -1,
            temperature: i16::MAX,
            voltages: pvolts,
            current_battery: (p.now.panel_w / pv * 100.0).round().clamp(0.0, 32767.0) as i16,
            id: 1,
            battery_function: MavBatteryFunction::MAV_BATTERY_FUNCTION_UNKNOWN,
            mavtype: MavBatteryType::MAV_BATTERY_TYPE_UNKNOWN,
            battery_remaining: -1,
        };
        [Msg::BATTERY_STATUS(batt), Msg::BATTERY_STATUS(panel)]
    }

    fn build(&self, id: u32) -> Vec<Msg> {
        let p = &self.plant;
        let sn = &self.sensors;
        let t_ms = self.time_boot_ms();
        let (lat, lon) = p.lat_lon_at(sn.gps_north_east_m(p));
        let vned = sn.gps_velocity_ned_mps(p);
        let [roll, pitch, yaw] = sn.attitude_rad(p);
        let baro_h = sn.baro_h_m(p);
        match id {
            ids::HEARTBEAT => vec![self.heartbeat()],
            ids::SYS_STATUS => {
                let s = MavSysStatusSensor::MAV_SYS_STATUS_SENSOR_3D_GYRO
                    | MavSysStatusSensor::MAV_SYS_STATUS_SENSOR_3D_ACCEL
                    | MavSysStatusSensor::MAV_SYS_STATUS_SENSOR_GPS
                    | MavSysStatusSensor::MAV_SYS_STATUS_SENSOR_DIFFERENTIAL_PRESSURE
                    | MavSysStatusSensor::MAV_SYS_STATUS_SENSOR_BATTERY
                    | MavSysStatusSensor::MAV_SYS_STATUS_AHRS;
                let v = p.battery_voltage_v();
                let cur_a = if v > 0.0 {
                    -p.now.battery_net_w / v
                } else {
                    0.0
                };
                vec![Msg::SYS_STATUS(SYS_STATUS_DATA {
                    onboard_control_sensors_present: s,
                    onboard_control_sensors_enabled: s,
                    // ArduPilot reports the fence healthy when it is not breached, even if
                    // no fence is present (MAVProxy warns "fence breach" otherwise).
                    onboard_control_sensors_health: s
                        | MavSysStatusSensor::MAV_SYS_STATUS_GEOFENCE
                        | MavSysStatusSensor::MAV_SYS_STATUS_AHRS,
                    load: 100,
                    voltage_battery: (v * 1000.0) as u16,
                    current_battery: centiamps(cur_a),
                    battery_remaining: (p.battery.soc() * 100.0).round() as i8,
                    ..SYS_STATUS_DATA::DEFAULT
                })]
            }
            ids::SYSTEM_TIME => vec![Msg::SYSTEM_TIME(SYSTEM_TIME_DATA {
                time_unix_usec: self.sim_unix_us(),
                time_boot_ms: t_ms,
            })],
            ids::GPS_RAW_INT => {
                let gs = (vned[0] * vned[0] + vned[1] * vned[1]).sqrt();
                let cog = dynsoar::physics::frames::wrap_2pi(vned[1].atan2(vned[0]));
                vec![Msg::GPS_RAW_INT(GPS_RAW_INT_DATA {
                    time_usec: self.sim_unix_us(),
                    lat: (lat * 1e7).round() as i32,
                    lon: (lon * 1e7).round() as i32,
                    alt: ((p.home_alt_m + sn.gps_h_m(p)) * 1000.0).round() as i32,
                    eph: 100,
                    epv: 150,
                    vel: (gs * 100.0).round().clamp(0.0, 65534.0) as u16,
                    cog: (cog.to_degrees() * 100.0).round().clamp(0.0, 35999.0) as u16,
                    fix_type: GpsFixType::GPS_FIX_TYPE_3D_FIX,
                    satellites_visible: 12,
                })]
            }
            ids::ATTITUDE => vec![Msg::ATTITUDE(ATTITUDE_DATA {
                time_boot_ms: t_ms,
                roll: roll as f32,
                pitch: pitch as f32,
                yaw: yaw as f32,
                rollspeed: p.now.roll_rate as f32,
                pitchspeed: p.now.pitch_rate as f32,
                yawspeed: p.now.yaw_rate as f32,
            })],
            ids::GLOBAL_POSITION_INT => vec![Msg::GLOBAL_POSITION_INT(GLOBAL_POSITION_INT_DATA {
                time_boot_ms: t_ms,
                lat: (lat * 1e7).round() as i32,
                lon: (lon * 1e7).round() as i32,
                alt: ((p.home_alt_m + baro_h) * 1000.0).round() as i32,
                relative_alt: (baro_h * 1000.0).round() as i32,
                vx: (vned[0] * 100.0).round().clamp(-32767.0, 32767.0) as i16,
                vy: (vned[1] * 100.0).round().clamp(-32767.0, 32767.0) as i16,
                vz: (vned[2] * 100.0).round().clamp(-32767.0, 32767.0) as i16,
                hdg: (dynsoar::physics::frames::wrap_2pi(yaw).to_degrees() * 100.0)
                    .round()
                    .clamp(0.0, 35999.0) as u16,
            })],
            ids::VFR_HUD => {
                let gs = (vned[0] * vned[0] + vned[1] * vned[1]).sqrt();
                vec![Msg::VFR_HUD(VFR_HUD_DATA {
                    airspeed: sn.airspeed_mps(p) as f32,
                    groundspeed: gs as f32,
                    alt: (p.home_alt_m + baro_h) as f32,
                    climb: (-vned[2]) as f32,
                    heading: dynsoar::physics::frames::wrap_2pi(yaw).to_degrees().round() as i16
                        % 360,
                    throttle: (p.now.throttle * 100.0).round() as u16,
                })]
            }
            ids::BATTERY_STATUS => self.battery_msgs().to_vec(),
            ids::WIND => {
                let (from_deg, speed) = sn.wind(p);
                vec![Msg::WIND(WIND_DATA {
                    direction: from_deg as f32,
                    speed: speed as f32,
                    speed_z: 0.0,
                })]
            }
            ids::DISTANCE_SENSOR => match (sn.rangefinder_m(p), &sn.cfg.rangefinder) {
                (Some(d), Some(r)) => vec![Msg::DISTANCE_SENSOR(DISTANCE_SENSOR_DATA {
                    time_boot_ms: t_ms,
                    min_distance: (r.min_range_m * 100.0).round() as u16,
                    max_distance: (r.max_range_m * 100.0).round() as u16,
                    current_distance: (d * 100.0).round().clamp(0.0, 65534.0) as u16,
                    mavtype: MavDistanceSensor::MAV_DISTANCE_SENSOR_LASER,
                    id: 0,
                    orientation: MavSensorOrientation::MAV_SENSOR_ROTATION_PITCH_270,
                    covariance: 255,
                })],
                _ => Vec::new(),
            },
            ids::AUTOPILOT_VERSION => vec![Msg::AUTOPILOT_VERSION(AUTOPILOT_VERSION_DATA {
                capabilities: MavProtocolCapability::MAV_PROTOCOL_CAPABILITY_MAVLINK2
                    | MavProtocolCapability::MAV_PROTOCOL_CAPABILITY_PARAM_FLOAT
                    | MavProtocolCapability::MAV_PROTOCOL_CAPABILITY_COMMAND_INT
                    | MavProtocolCapability::MAV_PROTOCOL_CAPABILITY_SET_ATTITUDE_TARGET
                    | MavProtocolCapability::MAV_PROTOCOL_CAPABILITY_MISSION_INT,
                uid: 0x4459_4E53_4F41_5231,
                flight_sw_version: (4 << 24) | (5 << 16) | 255,
                ..AUTOPILOT_VERSION_DATA::DEFAULT
            })],
            ids::HOME_POSITION => vec![Msg::HOME_POSITION(HOME_POSITION_DATA {
                latitude: (p.home_lat_deg * 1e7).round() as i32,
                longitude: (p.home_lon_deg * 1e7).round() as i32,
                altitude: (p.home_alt_m * 1000.0).round() as i32,
                q: [1.0, 0.0, 0.0, 0.0],
                ..HOME_POSITION_DATA::DEFAULT
            })],
            _ => Vec::new(),
        }
    }

    /// Send the streams that are due.
    pub fn emit_streams(&mut self) {
        let t = self.plant.t_s;
        // Group endpoints per message so one instance goes to all that want it now.
        let mut due: BTreeMap<u32, Vec<usize>> = BTreeMap::new();
        for (k, s) in self.streams.iter_mut().enumerate() {
            for (id, (iv, next)) in s.table.iter_mut() {
                if t + 1e-9 >= *next {
                    due.entry(*id).or_default().push(k);
                    *next = if t - *next > *iv {
                        t + *iv
                    } else {
                        *next + *iv
                    };
                }
            }
        }
        for (id, eps) in due {
            for msg in self.build(id) {
                self.send_to(&eps, &msg);
            }
        }
    }

    /// Periodic work after each physics step: ground contact report, streams, queues.
    pub fn after_step(&mut self) {
        self.min_h_m = self.min_h_m.min(self.plant.state.h_m);
        if let Some(gc) = self.plant.ground {
            if !self.ground_reported {
                self.ground_reported = true;
                let text = format!(
                    "Ground contact at t={:.1}s V={:.1}m/s: flight ended",
                    gc.t_s, gc.v_mps
                );
                self.say(MavSeverity::MAV_SEVERITY_CRITICAL, &text);
                eprintln!("dynsoar-sitl: {text}");
            }
        }
        self.emit_streams();
        let t = self.plant.t_s;
        for ep in self.endpoints.iter_mut() {
            ep.flush(t);
        }
        if t - self.tlog_flush_t >= TLOG_FLUSH_S {
            self.tlog_flush_t = t;
            if let Some(w) = self.tlog.as_mut() {
                let _ = w.flush();
            }
        }
    }

    /// Read and handle everything that arrived on every endpoint.
    pub fn poll_inputs(&mut self) {
        let t = self.plant.t_s;
        for k in 0..self.endpoints.len() {
            let datagrams = self.endpoints[k].poll(t);
            for d in datagrams {
                for fr in mav::parse_datagram(&d) {
                    self.handle_frame(k, fr);
                }
            }
        }
    }

    fn handle_frame(&mut self, from: usize, fr: FrameResult) {
        match fr {
            FrameResult::Message {
                header, msg, bytes, ..
            } => {
                self.counters.frames_ok += 1;
                self.log(&bytes);
                let sys = header.system_id as u8;
                let comp = header.component_id;
                if sys == VEHICLE_SYSID && comp == AUTOPILOT_COMPID {
                    // Our own frame echoed back: never route it again.
                    return;
                }
                self.endpoints[from].seen.insert((sys, comp));
                if self.observe {
                    match msg.as_ref() {
                        Msg::NAMED_VALUE_FLOAT(n) => self.observed.push(Observed {
                            t_s: self.plant.t_s,
                            name: n.name.to_str().unwrap_or("").to_string(),
                            value: f64::from(n.value),
                            text: String::new(),
                        }),
                        Msg::STATUSTEXT(st) => self.observed.push(Observed {
                            t_s: self.plant.t_s,
                            name: "STATUSTEXT".to_string(),
                            value: f64::NAN,
                            text: st.text.to_str().unwrap_or("").to_string(),
                        }),
                        _ => {}
                    }
                }
                let (local, fwd) = self.route(from, &msg);
                for k in fwd {
                    self.counters.forwarded += 1;
                    let t = self.plant.t_s;
                    self.endpoints[k].send(t, &bytes);
                }
                if local {
                    self.handle_message(from, *msg, &bytes);
                }
            }
            FrameResult::BadCrc { .. } => self.counters.bad_crc += 1,
            FrameResult::UnknownMessage { .. } => self.counters.unknown_msg += 1,
            FrameResult::Undecodable { .. } => self.counters.undecodable += 1,
            FrameResult::Junk { len } => self.counters.junk_bytes += len as u64,
        }
    }

    /// ArduPilot's routing (`MAVLink_routing.cpp`): broadcast to all other links, targeted
    /// to links where the target was seen; handle locally what is for us.
    fn route(&self, from: usize, msg: &Msg) -> (bool, Vec<usize>) {
        let ts = msg.target_system_id();
        let tc = msg.target_component_id();
        let others = (0..self.endpoints.len()).filter(|&k| k != from);
        match ts {
            None | Some(0) => (true, others.collect()),
            Some(s) => {
                let c = tc.unwrap_or(0);
                let local = s == VEHICLE_SYSID && (c == 0 || c == AUTOPILOT_COMPID);
                let fwd = others
                    .filter(|&k| {
                        self.endpoints[k]
                            .seen
                            .iter()
                            .any(|&(ss, cc)| ss == s && (c == 0 || cc == c))
                    })
                    .collect();
                (local, fwd)
            }
        }
    }

    fn ack(&mut self, to: usize, cmd: MavCmd, result: MavResult) {
        if result == MavResult::MAV_RESULT_UNSUPPORTED {
            self.counters.unsupported_commands += 1;
        }
        self.send_to(&[to], &command_ack(cmd, result));
    }

    fn set_mode(&mut self, base_mode: u32, custom: u32) -> MavResult {
        if base_mode & 1 == 0 {
            return MavResult::MAV_RESULT_UNSUPPORTED;
        }
        match PlaneMode::from_number(custom) {
            Some(m) => {
                if self.plant.ground.is_some() {
                    // The mode still changes on the ground, as ArduPlane's would.
                }
                self.ap.enter_mode(m, &self.plant);
                MavResult::MAV_RESULT_ACCEPTED
            }
            None => MavResult::MAV_RESULT_FAILED,
        }
    }

    fn handle_message(&mut self, from: usize, msg: Msg, raw: &[u8]) {
        match msg {
            Msg::SET_ATTITUDE_TARGET(d) => {
                let mask = d.type_mask;
                let att = if mask
                    .contains(AttitudeTargetTypemask::ATTITUDE_TARGET_TYPEMASK_ATTITUDE_IGNORE)
                {
                    None
                } else {
                    match euler_from_quaternion(d.q) {
                        Some((r, p, _)) => Some((r, p)),
                        None => {
                            self.ap.counters.bad_setpoints += 1;
                            return;
                        }
                    }
                };
                let thr = if mask
                    .contains(AttitudeTargetTypemask::ATTITUDE_TARGET_TYPEMASK_THROTTLE_IGNORE)
                {
                    None
                } else {
                    Some(f64::from(d.thrust))
                };
                if att.is_none() && thr.is_none() {
                    return;
                }
                let bank = self.ap.roll_limit_rad(&self.plant);
                self.ap.attitude_target(self.plant.t_s, att, thr, bank);
            }
            Msg::SET_MODE(d) => {
                let r = self.set_mode(d.base_mode.bits() as u32, d.custom_mode);
                // ArduPilot acknowledges SET_MODE with a COMMAND_ACK whose command is 11 (the
                // message id), which is not a MAV_CMD value: build the frame by hand.
                self.send_frame_to(&[from], |h| mav::command_ack_frame(h, 11, r));
            }
            Msg::COMMAND_LONG(d) => {
                let p = [
                    d.param1, d.param2, d.param3, d.param4, d.param5, d.param6, d.param7,
                ];
                let r = self.command(from, d.command, p, None);
                if let Some(r) = r {
                    self.ack(from, d.command, r);
                }
            }
            Msg::COMMAND_INT(d) => {
                let p = [d.param1, d.param2, d.param3, d.param4, 0.0, 0.0, d.z];
                let r = self.command(from, d.command, p, Some((d.x, d.y, d.frame)));
                if let Some(r) = r {
                    self.ack(from, d.command, r);
                }
            }
            Msg::PARAM_REQUEST_LIST(_) => {
                let n = PARAMS.len() as u16;
                for (i, pd) in PARAMS.iter().enumerate() {
                    let v = self.param_get(pd.name);
                    self.send_to(&[from], &param_value(pd.name, v as f32, i as u16, n));
                }
            }
            Msg::PARAM_REQUEST_READ(d) => {
                let name = param_id_to_string(&d.param_id);
                let idx = if d.param_index >= 0 {
                    Some(d.param_index as usize).filter(|&i| i < PARAMS.len())
                } else {
                    PARAMS.iter().position(|p| p.name == name)
                };
                match idx {
                    Some(i) => {
                        let pd = PARAMS[i];
                        let v = self.param_get(pd.name);
                        self.send_to(
                            &[from],
                            &param_value(pd.name, v as f32, i as u16, PARAMS.len() as u16),
                        );
                    }
                    None => self.counters.unknown_params += 1,
                }
            }
            Msg::PARAM_SET(d) => {
                let name = param_id_to_string(&d.param_id);
                match PARAMS.iter().position(|p| p.name == name) {
                    Some(i) => {
                        let pd = PARAMS[i];
                        let v = f64::from(d.param_value);
                        if v.is_finite() && v >= pd.min && v <= pd.max {
                            self.param_set(pd.name, v);
                        } else {
                            self.counters.bad_param_values += 1;
                        }
                        let now = self.param_get(pd.name);
                        self.send_all(&param_value(
                            pd.name,
                            now as f32,
                            i as u16,
                            PARAMS.len() as u16,
                        ));
                    }
                    None => self.counters.unknown_params += 1,
                }
            }
            Msg::MISSION_REQUEST_LIST(_) => {
                // No missions, fences or rally points: an empty list of the requested type.
                // `mission_type` is an extension field (payload byte 2) that this build of the
                // crate does not decode, so it is read from the raw frame and echoed back.
                let mission_type = mav_payload(raw).get(2).copied().unwrap_or(0);
                let (sys, comp) = mav_sender(raw);
                let count = MISSION_COUNT_DATA {
                    count: 0,
                    target_system: sys,
                    target_component: comp,
                };
                self.send_frame_to(&[from], |h| {
                    encode_v2_extended(h, &count, &[mission_type, 0, 0, 0, 0])
                });
            }
            Msg::REQUEST_DATA_STREAM(d) => self.request_data_stream(from, &d),
            _ => {}
        }
    }

    /// A command: `None` means no ACK (never used today), else the result.
    fn command(
        &mut self,
        from: usize,
        cmd: MavCmd,
        p: [f32; 7],
        int_pos: Option<(i32, i32, MavFrame)>,
    ) -> Option<MavResult> {
        let r = match cmd {
            MavCmd::MAV_CMD_DO_SET_MODE => self.set_mode(p[0] as u32, p[1] as u32),
            MavCmd::MAV_CMD_COMPONENT_ARM_DISARM => {
                if p[0] == 1.0 {
                    self.ap.armed = true;
                    MavResult::MAV_RESULT_ACCEPTED
                } else if p[0] == 0.0 {
                    // ArduPlane refuses to disarm in flight unless forced (21196).
                    if self.plant.ground.is_some() || p[1] == 21196.0 {
                        self.ap.armed = false;
                        MavResult::MAV_RESULT_ACCEPTED
                    } else {
                        MavResult::MAV_RESULT_DENIED
                    }
                } else {
                    MavResult::MAV_RESULT_DENIED
                }
            }
            MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL => {
                let id = p[0] as u32;
                let iv_us = p[1];
                if !REQUESTABLE.contains(&id) {
                    MavResult::MAV_RESULT_UNSUPPORTED
                } else if !iv_us.is_finite() || iv_us < -1.0 {
                    MavResult::MAV_RESULT_DENIED
                } else {
                    let t = self.plant.t_s;
                    let table = &mut self.streams[from].table;
                    if iv_us == -1.0 {
                        table.remove(&id);
                    } else if iv_us == 0.0 {
                        match DEFAULT_STREAMS.iter().find(|(i, _)| *i == id) {
                            Some((_, iv)) => {
                                table.insert(id, (*iv, t));
                            }
                            None => {
                                table.remove(&id);
                            }
                        }
                    } else {
                        // ArduPilot clamps to 1 ms .. 60 s.
                        let iv = (f64::from(iv_us) * 1e-6).clamp(0.001, 60.0);
                        table.insert(id, (iv, t));
                    }
                    MavResult::MAV_RESULT_ACCEPTED
                }
            }
            MavCmd::MAV_CMD_REQUEST_MESSAGE => {
                let id = p[0] as u32;
                if REQUESTABLE.contains(&id) {
                    // The ACK goes first, then the message (as ArduPilot does).
                    self.ack(from, cmd, MavResult::MAV_RESULT_ACCEPTED);
                    for m in self.build(id) {
                        self.send_to(&[from], &m);
                    }
                    return None;
                }
                MavResult::MAV_RESULT_UNSUPPORTED
            }
            MavCmd::MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES => {
                self.ack(from, cmd, MavResult::MAV_RESULT_ACCEPTED);
                for m in self.build(ids::AUTOPILOT_VERSION) {
                    self.send_to(&[from], &m);
                }
                return None;
            }
            MavCmd::MAV_CMD_DO_REPOSITION => self.reposition(p, int_pos),
            MavCmd::MAV_CMD_DO_CHANGE_SPEED => {
                // param1 speed type (0/1 airspeed; ground speed is not supported), param2
                // speed m/s (-1 = no change). Sets the navigation controller's airspeed.
                let v = f64::from(p[1]);
                let vmin = self.plant.model.aircraft.v_min_mps;
                if p[0] > 1.5 {
                    MavResult::MAV_RESULT_UNSUPPORTED
                } else if v == -1.0 {
                    MavResult::MAV_RESULT_ACCEPTED
                } else if v.is_finite() && v >= vmin && v <= 60.0 {
                    self.ap.cfg.cruise_speed_mps = v;
                    MavResult::MAV_RESULT_ACCEPTED
                } else {
                    MavResult::MAV_RESULT_DENIED
                }
            }
            _ => MavResult::MAV_RESULT_UNSUPPORTED,
        };
        Some(r)
    }

    /// `MAV_CMD_DO_REPOSITION`: param2 bit 0 = change mode to GUIDED, param3 radius (m, 0 =
    /// default), param4 != 0 counter-clockwise; lat/lon (x/y 1e7 in COMMAND_INT, param5/6 in
    /// COMMAND_LONG), altitude z/param7 (relative or AMSL by frame).
    fn reposition(&mut self, p: [f32; 7], int_pos: Option<(i32, i32, MavFrame)>) -> MavResult {
        let change_mode = (p[1] as u32) & 1 == 1;
        if self.ap.mode != PlaneMode::Guided && !change_mode {
            return MavResult::MAV_RESULT_FAILED;
        }
        let (lat, lon, relative) = match int_pos {
            Some((x, y, frame)) => (
                f64::from(x) * 1e-7,
                f64::from(y) * 1e-7,
                !matches!(
                    frame,
                    MavFrame::MAV_FRAME_GLOBAL | MavFrame::MAV_FRAME_GLOBAL_INT
                ),
            ),
            None => (f64::from(p[4]), f64::from(p[5]), true),
        };
        let alt = f64::from(p[6]);
        if !(lat.is_finite() && lon.is_finite() && alt.is_finite()) {
            return MavResult::MAV_RESULT_DENIED;
        }
        let pl = &self.plant;
        let [cur_n, cur_e] = pl.north_east_m();
        let (n, e) = if lat == 0.0 && lon == 0.0 {
            (cur_n, cur_e)
        } else {
            let r = 6_371_000.0;
            (
                (lat - pl.home_lat_deg).to_radians() * r,
                (lon - pl.home_lon_deg).to_radians() * r * pl.home_lat_deg.to_radians().cos(),
            )
        };
        if n.abs() > 1e5 || e.abs() > 1e5 {
            // Outside the SITL's 100 km "fence".
            return MavResult::MAV_RESULT_DENIED;
        }
        let h = if alt == 0.0 {
            self.ap.guided.height_m
        } else if relative {
            alt
        } else {
            alt - pl.home_alt_m
        };
        if !(1.0..=5000.0).contains(&h) {
            return MavResult::MAV_RESULT_DENIED;
        }
        let radius = if p[2] > 0.0 && p[2].is_finite() {
            f64::from(p[2]).clamp(10.0, 5000.0)
        } else {
            self.ap.cfg.loiter_radius_m
        };
        let c = Circle {
            north_m: n,
            east_m: e,
            radius_m: radius,
            clockwise: p[3] == 0.0,
            height_m: h,
        };
        if change_mode && self.ap.mode != PlaneMode::Guided {
            self.ap.enter_mode(PlaneMode::Guided, &self.plant);
        }
        self.ap.set_guided_point(c);
        MavResult::MAV_RESULT_ACCEPTED
    }

    /// Legacy `REQUEST_DATA_STREAM` (MAVProxy sends it on connect): ArduPilot's stream groups,
    /// EXTENDED_STATUS = SYS_STATUS + GPS_RAW_INT, POSITION = GLOBAL_POSITION_INT,
    /// EXTRA1 = ATTITUDE, EXTRA2 = VFR_HUD, EXTRA3 = SYSTEM_TIME + WIND + BATTERY_STATUS,
    /// ALL = all of them; rate in Hz, `start_stop = 0` stops the group.
    fn request_data_stream(&mut self, from: usize, d: &REQUEST_DATA_STREAM_DATA) {
        use mavlink::dialects::ardupilotmega::MavDataStream as S;
        let group: &[u32] = match d.req_stream_id {
            S::MAV_DATA_STREAM_EXTENDED_STATUS => &[ids::SYS_STATUS, ids::GPS_RAW_INT],
            S::MAV_DATA_STREAM_POSITION => &[ids::GLOBAL_POSITION_INT],
            S::MAV_DATA_STREAM_EXTRA1 => &[ids::ATTITUDE],
            S::MAV_DATA_STREAM_EXTRA2 => &[ids::VFR_HUD],
            S::MAV_DATA_STREAM_EXTRA3 => &[ids::SYSTEM_TIME, ids::WIND, ids::BATTERY_STATUS],
            S::MAV_DATA_STREAM_ALL => &[
                ids::SYS_STATUS,
                ids::GPS_RAW_INT,
                ids::GLOBAL_POSITION_INT,
                ids::ATTITUDE,
                ids::VFR_HUD,
                ids::SYSTEM_TIME,
                ids::WIND,
                ids::BATTERY_STATUS,
            ],
            _ => &[],
        };
        let t = self.plant.t_s;
        let Some(streams) = self.streams.get_mut(from) else {
            return;
        };
        for id in group {
            if d.start_stop == 0 || d.req_message_rate == 0 {
                streams.table.remove(id);
            } else {
                let iv = (1.0 / f64::from(d.req_message_rate)).clamp(0.001, 60.0);
                streams.table.insert(*id, (iv, t));
            }
        }
    }

    fn param_get(&self, name: &str) -> f64 {
        let w = &self.plant.model.wind;
        match name {
            "GUID_TIMEOUT" => self.ap.guid_timeout_s,
            "SIM_WIND_DIR" => w.from_rad.to_degrees(),
            "SIM_WIND_EXP" => match w.profile {
                WindProfile::PowerLaw { exponent, .. } => exponent,
                _ => self.wind_exp,
            },
            "SIM_WIND_HREF" => match w.profile {
                WindProfile::PowerLaw { h_ref_m, .. } | WindProfile::Log { h_ref_m, .. } => h_ref_m,
                WindProfile::Calm => self.wind_href,
            },
            "SIM_WIND_SPD" => w.profile.v_ref_mps(),
            "SIM_WIND_TURB" => self.plant.gust.sigma_mps,
            "ROLL_LIMIT_DEG" => self.ap.cfg.roll_limit_deg,
            "PTCH_LIM_MAX_DEG" => self.ap.cfg.pitch_max_deg,
            "PTCH_LIM_MIN_DEG" => self.ap.cfg.pitch_min_deg,
            "AIRSPEED_MIN" => self.ap.cfg.airspeed_min_mps,
            "AIRSPEED_CRUISE" => self.ap.cfg.cruise_speed_mps,
            "THR_MAX" => self.ap.cfg.throttle_max * 100.0,
            _ => f64::NAN,
        }
    }

    fn param_set(&mut self, name: &str, v: f64) {
        let mut w: WindField = self.plant.model.wind;
        match name {
            "GUID_TIMEOUT" => {
                self.ap.guid_timeout_s = v;
                return;
            }
            "SIM_WIND_TURB" => {
                self.plant.set_gust_sigma(v);
                return;
            }
            "ROLL_LIMIT_DEG" => {
                self.ap.cfg.roll_limit_deg = v;
                return;
            }
            "PTCH_LIM_MAX_DEG" => {
                self.ap.cfg.pitch_max_deg = v;
                return;
            }
            "PTCH_LIM_MIN_DEG" => {
                self.ap.cfg.pitch_min_deg = v;
                return;
            }
            "AIRSPEED_MIN" => {
                self.ap.cfg.airspeed_min_mps = v;
                return;
            }
            "AIRSPEED_CRUISE" => {
                self.ap.cfg.cruise_speed_mps = v;
                return;
            }
            "THR_MAX" => {
                self.ap.cfg.throttle_max = v / 100.0;
                return;
            }
            "SIM_WIND_DIR" => w.from_rad = v.to_radians(),
            "SIM_WIND_EXP" => {
                self.wind_exp = v;
                if let WindProfile::PowerLaw {
                    v_ref_mps, h_ref_m, ..
                } = w.profile
                {
                    w.profile = WindProfile::PowerLaw {
                        v_ref_mps,
                        h_ref_m,
                        exponent: v,
                    };
                }
            }
            "SIM_WIND_HREF" => {
                self.wind_href = v;
                w.profile = match w.profile {
                    WindProfile::PowerLaw {
                        v_ref_mps,
                        exponent,
                        ..
                    } => WindProfile::PowerLaw {
                        v_ref_mps,
                        h_ref_m: v,
                        exponent,
                    },
                    WindProfile::Log {
                        v_ref_mps,
                        roughness_m,
                        ..
                    } => WindProfile::Log {
                        v_ref_mps,
                        h_ref_m: v,
                        roughness_m,
                    },
                    WindProfile::Calm => WindProfile::Calm,
                };
            }
            "SIM_WIND_SPD" => {
                w.profile = match w.profile {
                    WindProfile::Calm if v > 0.0 => WindProfile::PowerLaw {
                        v_ref_mps: v,
                        h_ref_m: self.wind_href,
                        exponent: self.wind_exp,
                    },
                    other => other.with_v_ref(v),
                };
            }
            _ => return,
        }
        self.plant.set_wind(w);
        let text = format!(
            "SIM wind: {:.1} m/s at {:.0} m, p={:.3}, from {:.0} deg",
            w.profile.v_ref_mps(),
            self.param_get("SIM_WIND_HREF"),
            self.param_get("SIM_WIND_EXP"),
            wrap_pi(w.from_rad).to_degrees()
        );
        self.say(MavSeverity::MAV_SEVERITY_INFO, &text);
    }
}

/// The payload of a raw MAVLink 1/2 frame (empty if malformed).
fn mav_payload(raw: &[u8]) -> &[u8] {
    let (hdr, len) = match raw.first() {
        Some(&mav::STX_V2) => (10usize, raw.get(1).copied().unwrap_or(0) as usize),
        Some(&mav::STX_V1) => (6usize, raw.get(1).copied().unwrap_or(0) as usize),
        _ => return &[],
    };
    raw.get(hdr..hdr + len).unwrap_or(&[])
}

/// `(sysid, compid)` of a raw frame's sender.
fn mav_sender(raw: &[u8]) -> (u8, u8) {
    match raw.first() {
        Some(&mav::STX_V2) => (
            raw.get(5).copied().unwrap_or(0),
            raw.get(6).copied().unwrap_or(0),
        ),
        _ => (
            raw.get(3).copied().unwrap_or(0),
            raw.get(4).copied().unwrap_or(0),
        ),
    }
}

#[cfg(test)]
mod tests {
    use super::centiamps;

    #[test]
    fn a_measured_current_is_never_sent_as_the_unknown_marker() {
        assert_eq!(centiamps(-0.012), 0);
        assert_eq!(centiamps(-0.006), 0);
        assert_eq!(centiamps(-0.016), -2);
        assert_eq!(centiamps(1.234), 123);
        assert_eq!(centiamps(-2.5), -250);
        assert_eq!(centiamps(1e9), 32767);
        assert_eq!(centiamps(f64::NAN), 0);
    }
}
