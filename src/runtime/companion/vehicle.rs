//! Input validation: autopilot messages checked (finite, in range) into a [`VehicleState`].
//! Nothing here decides anything; a value that fails a check is refused and counted, and
//! the state keeps its last good value.

use crate::physics::frames::wrap_2pi;
use mavlink::dialects::ardupilotmega as apm;
use std::time::Instant;

/// The autopilot's clock: its `time_boot_ms` extrapolated with the measured ratio of its
/// clock to the wall clock (1 on a real aircraft, N under a SITL at speed-up N).
#[derive(Debug, Clone, Copy, Default)]
pub struct VehicleClock {
    boot_s: f64,
    at: Option<Instant>,
    rate: f64,
    anchor: Option<(f64, Instant)>,
}

impl VehicleClock {
    /// A new `time_boot_ms` received at wall time `now`.
    pub fn update(&mut self, boot_ms: u32, now: Instant) {
        let b = boot_ms as f64 * 1e-3;
        if let Some((b0, w0)) = self.anchor {
            let dw = now.saturating_duration_since(w0).as_secs_f64();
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

    /// Flight seconds per wall second (1 until measured).
    pub fn rate(&self) -> f64 {
        if self.rate > 0.0 {
            self.rate
        } else {
            1.0
        }
    }

    /// Has any `time_boot_ms` arrived?
    pub fn known(&self) -> bool {
        self.at.is_some()
    }

    /// Flight time at wall time `now` (extrapolated), s.
    pub fn now(&self, now: Instant) -> f64 {
        match self.at {
            Some(at) => self.boot_s + now.saturating_duration_since(at).as_secs_f64() * self.rate(),
            None => 0.0,
        }
    }
}

/// The message streams the companion requests and needs, with their MAVLink ids.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Stream {
    /// ATTITUDE (#30): roll, pitch, yaw; paces the setpoints.
    Attitude,
    /// GLOBAL_POSITION_INT (#33): position, height, climb rate.
    Position,
    /// VFR_HUD (#74): airspeed.
    Airspeed,
    /// WIND (#168).
    Wind,
    /// BATTERY_STATUS (#147).
    Battery,
    /// SYSTEM_TIME (#2): UTC for the sun.
    Time,
}

impl Stream {
    /// Every stream, in request order.
    pub const ALL: [Stream; 6] = [
        Stream::Attitude,
        Stream::Position,
        Stream::Airspeed,
        Stream::Wind,
        Stream::Battery,
        Stream::Time,
    ];

    /// MAVLink message id.
    pub fn id(self) -> u32 {
        match self {
            Stream::Attitude => 30,
            Stream::Position => 33,
            Stream::Airspeed => 74,
            Stream::Wind => 168,
            Stream::Battery => 147,
            Stream::Time => 2,
        }
    }

    /// Message name.
    pub fn name(self) -> &'static str {
        match self {
            Stream::Attitude => "ATTITUDE",
            Stream::Position => "GLOBAL_POSITION_INT",
            Stream::Airspeed => "VFR_HUD",
            Stream::Wind => "WIND",
            Stream::Battery => "BATTERY_STATUS",
            Stream::Time => "SYSTEM_TIME",
        }
    }

    /// The stream a message belongs to.
    pub fn of(msg: &apm::MavMessage) -> Option<Stream> {
        Some(match msg {
            apm::MavMessage::ATTITUDE(_) => Stream::Attitude,
            apm::MavMessage::GLOBAL_POSITION_INT(_) => Stream::Position,
            apm::MavMessage::VFR_HUD(_) => Stream::Airspeed,
            apm::MavMessage::WIND(_) | apm::MavMessage::WIND_COV(_) => Stream::Wind,
            apm::MavMessage::BATTERY_STATUS(_) => Stream::Battery,
            apm::MavMessage::SYSTEM_TIME(_) => Stream::Time,
            _ => return None,
        })
    }
}

/// Arrival statistics of one stream, in flight time.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct StreamStat {
    /// Flight time of the last message, s.
    pub last_s: Option<f64>,
    /// Measured rate over the last complete window, Hz (None until one window passed).
    pub rate_hz: Option<f64>,
    window_start_s: Option<f64>,
    window_count: u32,
}

/// Shortest window the stream rates are measured over, s of flight time.
pub const RATE_WINDOW_S: f64 = 2.0;
/// Messages a window holds at least before it closes (unless it reaches
/// [`RATE_WINDOW_MAX_S`]): a 1 Hz stream over a lossy link is not judged on two messages.
pub const RATE_WINDOW_MESSAGES: u32 = 4;
/// Longest window, s of flight time.
pub const RATE_WINDOW_MAX_S: f64 = 10.0;

impl StreamStat {
    fn arrive(&mut self, t_s: f64) {
        self.last_s = Some(t_s);
        match self.window_start_s {
            Some(t0) if t_s < t0 => {
                self.window_start_s = Some(t_s);
                self.window_count = 0;
            }
            Some(t0)
                if t_s - t0 >= RATE_WINDOW_MAX_S
                    || (t_s - t0 >= RATE_WINDOW_S
                        && self.window_count + 1 >= RATE_WINDOW_MESSAGES) =>
            {
                self.rate_hz = Some((self.window_count + 1) as f64 / (t_s - t0));
                self.window_start_s = Some(t_s);
                self.window_count = 0;
            }
            Some(_) => self.window_count += 1,
            None => {
                self.window_start_s = Some(t_s);
                self.window_count = 0;
            }
        }
    }

    /// The rate at flight time `t_s`: the measured one, lowered when nothing arrived for
    /// longer than a window and four of its own intervals (a stream that stopped reads as
    /// slow, not as its old rate; a slow stream that lost two messages has not stopped).
    pub fn rate_at(&self, t_s: f64) -> Option<f64> {
        let r = self.rate_hz?;
        let since = t_s - self.last_s?;
        if since > RATE_WINDOW_S.max(4.0 / r.max(1e-3)) {
            Some(r.min(1.0 / since))
        } else {
            Some(r)
        }
    }
}

/// What we know about the vehicle: only values that passed their checks.
#[derive(Debug, Clone, Default)]
pub struct VehicleState {
    /// Autopilot system id (from its first vehicle heartbeat).
    pub sysid: Option<u8>,
    /// Autopilot component id.
    pub compid: u8,
    /// Custom mode of the last heartbeat.
    pub mode: Option<u32>,
    /// Armed flag of the last heartbeat.
    pub armed: bool,
    /// Wall time of the last heartbeat.
    pub last_hb_wall: Option<Instant>,
    /// Heartbeats arrive (and have not timed out).
    pub link_up: bool,
    /// Latitude, deg.
    pub lat_deg: Option<f64>,
    /// Longitude, deg.
    pub lon_deg: Option<f64>,
    /// Height above ground, m: the autopilot's `relative_alt` as received, replaced by the
    /// core with its fused height ([`super::height`]).
    pub h_m: Option<f64>,
    /// The autopilot's height above home (GLOBAL_POSITION_INT `relative_alt`), m.
    pub rel_alt_m: Option<f64>,
    /// Altitude above mean sea level (GLOBAL_POSITION_INT `alt`), m.
    pub alt_msl_m: f64,
    /// Ground velocity, NED, m/s (GLOBAL_POSITION_INT `vx`, `vy`, `vz`).
    pub v_ned_mps: [f64; 3],
    /// Climb rate, m/s (up positive).
    pub climb_mps: f64,
    /// Roll, rad.
    pub roll_rad: f64,
    /// Pitch, rad.
    pub pitch_rad: f64,
    /// True yaw, rad in `[0, 2 pi)`.
    pub yaw_rad: Option<f64>,
    /// Airspeed as VFR_HUD reports it: ArduPlane's equivalent airspeed, m/s.
    pub airspeed_mps: Option<f64>,
    /// UTC minus the autopilot's boot clock, s.
    pub unix_offset_s: Option<f64>,
    /// Battery state of charge 0..1 (NaN when unknown).
    pub soc: f64,
    /// Integrated electrical energy consumed (V x I of instance 0), J.
    pub consumed_j: f64,
    /// The autopilot's own counter, hJ.
    pub energy_consumed_hj: Option<i32>,
    /// Flight time of the last instance-0 BATTERY_STATUS, s.
    pub last_batt_flight_s: Option<f64>,
    /// Panel power (instance 1, an MPPT's input), W.
    pub solar_w: Option<f64>,
    /// Arrival statistics per stream.
    pub streams: std::collections::HashMap<Stream, StreamStat>,
}

/// What one validated message changed.
#[derive(Debug, Clone, PartialEq)]
pub enum Input {
    /// Nothing the core reacts to.
    None,
    /// A new attitude (the setpoint clock).
    Attitude,
    /// A new position and height.
    Position,
    /// A new airspeed (VFR_HUD), m/s.
    Airspeed(f64),
    /// A wind sample (speed and FROM direction) at the current height.
    Wind {
        /// Height, m (NaN when unknown).
        h_m: f64,
        /// Speed, m/s.
        speed_mps: f64,
        /// FROM direction, rad.
        from_rad: f64,
    },
    /// A wind sample as a NED vector (WIND_COV).
    WindNed {
        /// Height, m (NaN when unknown).
        h_m: f64,
        /// North component (air moving TO), m/s.
        n_mps: f64,
        /// East component, m/s.
        e_mps: f64,
    },
    /// Panel power measured (BATTERY_STATUS instance 1), W.
    Solar(f64),
    /// A BATTERY_STATUS of this instance arrived (0: the battery, 1: an MPPT's input).
    Battery(u8),
    /// A DISTANCE_SENSOR reading (any orientation; [`super::height`] validates it).
    Rangefinder(super::height::RangeReading),
    /// A value failed its check.
    Rejected(String),
}

fn finite(v: f64) -> Option<f64> {
    v.is_finite().then_some(v)
}

impl VehicleState {
    /// Altitude of home above mean sea level, m: GLOBAL_POSITION_INT `alt - relative_alt`
    /// (the ground a cycle near it is flown over); None before a position.
    pub fn home_alt_msl_m(&self) -> Option<f64> {
        let h = self.rel_alt_m?;
        let a = self.alt_msl_m - h;
        a.is_finite().then_some(a)
    }

    /// The ISA air density a cycle is flown in, kg/m^3: at the home altitude (sea level
    /// before a position is known).
    pub fn air_density_kg_m3(&self) -> f64 {
        crate::physics::atmosphere::isa_density_kg_m3(self.home_alt_msl_m().unwrap_or(0.0))
    }

    /// An empty state.
    pub fn new() -> VehicleState {
        VehicleState {
            soc: f64::NAN,
            ..Default::default()
        }
    }

    /// Check one message from the autopilot (not HEARTBEAT) and store what passes. `t_s` is
    /// the flight time after the message's own `time_boot_ms` was taken into the clock.
    pub fn ingest(&mut self, msg: &apm::MavMessage, t_s: f64) -> Input {
        if let Some(s) = Stream::of(msg) {
            self.streams.entry(s).or_default().arrive(t_s);
        }
        match msg {
            apm::MavMessage::ATTITUDE(a) => {
                let vals = [a.roll, a.pitch, a.yaw].map(|x| finite(x as f64));
                if let [Some(r), Some(p), Some(y)] = vals {
                    if r.abs() <= 3.2 && p.abs() <= 1.6 && y.abs() <= 7.0 {
                        self.roll_rad = r;
                        self.pitch_rad = p;
                        self.yaw_rad = Some(wrap_2pi(y));
                        return Input::Attitude;
                    }
                }
                Input::Rejected(format!("ATTITUDE {} {} {}", a.roll, a.pitch, a.yaw))
            }
            apm::MavMessage::GLOBAL_POSITION_INT(g) => {
                let lat = g.lat as f64 * 1e-7;
                let lon = g.lon as f64 * 1e-7;
                let h = g.relative_alt as f64 * 1e-3;
                if lat.abs() <= 90.0 && lon.abs() <= 180.0 && h.abs() < 20000.0 {
                    self.lat_deg = Some(lat);
                    self.lon_deg = Some(lon);
                    self.h_m = Some(h);
                    self.rel_alt_m = Some(h);
                    self.alt_msl_m = g.alt as f64 * 1e-3;
                    self.v_ned_mps = [g.vx, g.vy, g.vz].map(|c| c as f64 * 0.01);
                    self.climb_mps = -(g.vz as f64) * 0.01;
                    Input::Position
                } else {
                    Input::Rejected(format!("GLOBAL_POSITION_INT lat {lat} lon {lon} h {h} m"))
                }
            }
            apm::MavMessage::VFR_HUD(h) => match finite(h.airspeed as f64) {
                Some(a) if (0.0..150.0).contains(&a) => {
                    self.airspeed_mps = Some(a);
                    Input::Airspeed(a)
                }
                _ => Input::Rejected(format!("VFR_HUD airspeed {}", h.airspeed)),
            },
            apm::MavMessage::SYSTEM_TIME(t) => {
                if t.time_unix_usec > 1_000_000_000_000_000 {
                    self.unix_offset_s =
                        Some(t.time_unix_usec as f64 * 1e-6 - t.time_boot_ms as f64 * 1e-3);
                }
                Input::None
            }
            apm::MavMessage::WIND(w) => Input::Wind {
                h_m: self.h_m.unwrap_or(f64::NAN),
                speed_mps: w.speed as f64,
                from_rad: (w.direction as f64).to_radians(),
            },
            apm::MavMessage::WIND_COV(w) => Input::WindNed {
                h_m: self.h_m.unwrap_or(f64::NAN),
                n_mps: w.wind_x as f64,
                e_mps: w.wind_y as f64,
            },
            apm::MavMessage::DISTANCE_SENSOR(d) => {
                Input::Rangefinder(super::height::RangeReading {
                    distance_m: d.current_distance as f64 * 0.01,
                    min_m: d.min_distance as f64 * 0.01,
                    max_m: d.max_distance as f64 * 0.01,
                    orientation: d.orientation as u8,
                    quality: None,
                })
            }
            apm::MavMessage::BATTERY_STATUS(b) => self.battery(b, t_s),
            _ => Input::None,
        }
    }

    fn battery(&mut self, b: &apm::BATTERY_STATUS_DATA, t: f64) -> Input {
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
            return Input::Rejected(format!("BATTERY_STATUS id {} {volts} V {amps} A", b.id));
        }
        match b.id {
            0 => {
                let p = volts * amps;
                if let Some(t0) = self.last_batt_flight_s {
                    let dt = (t - t0).clamp(0.0, 5.0);
                    self.consumed_j += p * dt;
                }
                self.last_batt_flight_s = Some(t);
                if b.energy_consumed >= 0 {
                    self.energy_consumed_hj = Some(b.energy_consumed);
                }
                if (0..=100).contains(&b.battery_remaining) {
                    self.soc = b.battery_remaining as f64 / 100.0;
                }
                Input::Battery(0)
            }
            1 => {
                let p = (volts * amps).abs();
                self.solar_w = Some(p);
                Input::Solar(p)
            }
            id => Input::Battery(id),
        }
    }

    /// True airspeed, m/s: the equivalent airspeed scaled by `sqrt(rho_0 / rho)` of
    /// [`Self::air_density_kg_m3`].
    pub fn true_airspeed_mps(&self) -> Option<f64> {
        let eas = self.airspeed_mps?;
        Some(crate::physics::atmosphere::tas_from_eas_in_mps(
            eas,
            self.air_density_kg_m3(),
        ))
    }

    /// The measured state the tracker needs (None while airspeed, yaw or height is missing).
    pub fn measured(&self) -> Option<super::tracker::Measured> {
        let rho_kg_m3 = self.air_density_kg_m3();
        Some(super::tracker::Measured {
            airspeed_mps: crate::physics::atmosphere::tas_from_eas_in_mps(
                self.airspeed_mps?,
                rho_kg_m3,
            ),
            rho_kg_m3,
            yaw_rad: self.yaw_rad?,
            h_m: self.h_m?,
            climb_mps: self.climb_mps,
            roll_rad: self.roll_rad,
        })
    }

    /// Arrival statistics of a stream.
    pub fn stream(&self, s: Stream) -> StreamStat {
        self.streams.get(&s).copied().unwrap_or_default()
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    #[test]
    fn non_finite_and_out_of_range_inputs_are_refused_and_keep_the_last_good_value() {
        let mut v = VehicleState::new();
        let att = |r: f32| {
            apm::MavMessage::ATTITUDE(apm::ATTITUDE_DATA {
                roll: r,
                pitch: 0.1,
                yaw: 1.0,
                ..apm::ATTITUDE_DATA::DEFAULT
            })
        };
        assert_eq!(v.ingest(&att(0.2), 0.0), Input::Attitude);
        assert!(matches!(v.ingest(&att(f32::NAN), 0.1), Input::Rejected(_)));
        assert!(matches!(v.ingest(&att(9.0), 0.2), Input::Rejected(_)));
        assert_eq!(v.roll_rad, 0.2f32 as f64);
        let hud = |a: f32| {
            apm::MavMessage::VFR_HUD(apm::VFR_HUD_DATA {
                airspeed: a,
                ..apm::VFR_HUD_DATA::DEFAULT
            })
        };
        assert_eq!(v.ingest(&hud(12.0), 0.3), Input::Airspeed(12.0));
        for bad in [f32::NAN, f32::INFINITY, -1.0, 500.0] {
            assert!(matches!(v.ingest(&hud(bad), 0.4), Input::Rejected(_)));
        }
        assert_eq!(v.airspeed_mps, Some(12.0));
        let pos = |lat: i32| {
            apm::MavMessage::GLOBAL_POSITION_INT(apm::GLOBAL_POSITION_INT_DATA {
                lat,
                relative_alt: 30_000,
                ..apm::GLOBAL_POSITION_INT_DATA::DEFAULT
            })
        };
        assert_eq!(v.ingest(&pos(450_000_000), 0.5), Input::Position);
        assert!(matches!(v.ingest(&pos(i32::MAX), 0.6), Input::Rejected(_)));
        assert_eq!(v.lat_deg, Some(45.0));
        assert_eq!(v.h_m, Some(30.0));
    }

    #[test]
    fn the_air_density_is_the_isa_density_of_the_home_altitude() {
        let mut v = VehicleState::new();
        assert_eq!(v.air_density_kg_m3(), 1.225);
        // 60 m above a home at 1900 m AMSL: the cycle is flown in the air of 1900 m.
        let m = apm::MavMessage::GLOBAL_POSITION_INT(apm::GLOBAL_POSITION_INT_DATA {
            lat: 10_000_000,
            alt: 1_960_000,
            relative_alt: 60_000,
            ..apm::GLOBAL_POSITION_INT_DATA::DEFAULT
        });
        assert_eq!(v.ingest(&m, 0.0), Input::Position);
        assert!((v.home_alt_msl_m().unwrap() - 1900.0).abs() < 1e-6);
        let rho = v.air_density_kg_m3();
        assert!((rho - crate::physics::atmosphere::isa_density_kg_m3(1900.0)).abs() < 1e-12);
        assert!(rho < 1.03 && rho > 1.0, "{rho}");
    }

    #[test]
    fn stream_rates_are_measured_in_flight_time_and_a_stopped_stream_reads_slow() {
        let mut v = VehicleState::new();
        let m = apm::MavMessage::VFR_HUD(apm::VFR_HUD_DATA {
            airspeed: 12.0,
            ..apm::VFR_HUD_DATA::DEFAULT
        });
        for k in 0..=100 {
            v.ingest(&m, k as f64 * 0.04);
        }
        let s = v.stream(Stream::Airspeed);
        let r = s.rate_at(4.0).unwrap();
        assert!((r - 25.0).abs() < 1.0, "{r}");
        assert!(s.rate_at(14.0).unwrap() <= 0.1);
        assert!(v.stream(Stream::Wind).rate_at(4.0).is_none());
    }

    #[test]
    fn a_slow_stream_over_a_lossy_link_reads_near_its_delivered_rate() {
        // SYSTEM_TIME at 1 Hz with two messages in a row lost now and then (every tenth
        // and eleventh): over two seconds, or after two seconds without a message, that
        // would read 0.3-0.5 Hz; the window waits for enough messages and a stop takes four
        // intervals.
        let mut v = VehicleState::new();
        let m = apm::MavMessage::SYSTEM_TIME(apm::SYSTEM_TIME_DATA {
            time_unix_usec: 1_700_000_000_000_000,
            time_boot_ms: 0,
        });
        let mut lowest = f64::INFINITY;
        for k in 0..200u32 {
            if k % 10 == 4 || k % 10 == 5 {
                continue;
            }
            let t = f64::from(k);
            v.ingest(&m, t);
            // Judged at any time, also just before the next message arrives.
            for dt in [0.0, 0.5, 0.99, 1.99, 2.99] {
                if let Some(r) = v.stream(Stream::Time).rate_at(t + dt) {
                    if k % 10 == 3 || dt < 0.995 {
                        lowest = lowest.min(r);
                    }
                }
            }
        }
        // 80 % delivered: never judged below half the requested rate.
        assert!(lowest > 0.6, "{lowest}");
    }
}
