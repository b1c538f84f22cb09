//! What the autopilot measures, as opposed to what the plant does: baro height with a slow
//! drift and white noise, GPS position (correlated error) and velocity (white) noise,
//! airspeed and attitude noise, an EKF-like wind estimate, and an optional downward
//! rangefinder. Every setting comes from the scenario's `[sensors]` table; the defaults are
//! perfect sensors.
//!
//! # Processes (exact discretisations at the physics step `dt`)
//! A first-order Gauss-Markov error `e` with standard deviation `sigma` and correlation time
//! `tau` follows `e <- a e + sigma sqrt(1 - a^2) n`, `a = exp(-dt / tau)`, `n ~ N(0, 1)`.
//! White noise is a fresh `sigma n` each step. The random stream is a ChaCha8 seeded from
//! `[sensors] seed` and `[sim] seed`, and every step draws the same number of samples, so a
//! run is a pure function of its seeds and its inputs.
//!
//! # Wind
//! `exact`: the wind at the aircraft's height, gust included. `ekf`: one horizontal
//! vector `w_hat` (NED, where the air moves to) that follows the wind at the aircraft with
//! `dw_hat/dt = (w(h) - w_hat) / wind_lag_s`; it knows nothing of the height, so after a
//! climb or a descent it reports the wind of where the aircraft was (ArduPlane's EKF lags the
//! truth by 10-20 s after a height change).
//!
//! # Rangefinder
//! Body-fixed, pointing down (MAV_SENSOR_ROTATION_PITCH_270) over flat ground at home
//! altitude: slant range `h / (cos(roll) cos(pitch))` plus white noise, reported as
//! `max_range_m + 0.01` when out of range or tilted beyond 60 deg.

use crate::plant::Plant;
use dynsoar::config::scenario::{SensorsFile, WindMessage};
use dynsoar::physics::frames::{wrap_2pi, wrap_pi};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Largest tilt at which the rangefinder still sees the ground, rad.
const RANGEFINDER_TILT_MAX_RAD: f64 = 1.047_197_551_196_597_6;

/// One N(0, 1) sample (Box-Muller).
fn standard_normal<R: Rng>(rng: &mut R) -> f64 {
    let u1: f64 = rng.gen_range(f64::MIN_POSITIVE..1.0);
    let u2: f64 = rng.gen::<f64>();
    (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
}

/// One Gauss-Markov step.
fn gauss_markov(e: f64, sigma: f64, tau_s: f64, dt_s: f64, n: f64) -> f64 {
    let a = (-dt_s / tau_s).exp();
    a * e + sigma * (1.0 - a * a).sqrt() * n
}

/// The sensor errors and the wind estimate.
pub struct Sensors {
    /// Settings.
    pub cfg: SensorsFile,
    rng: ChaCha8Rng,
    /// Baro height offset (drift), m.
    pub baro_drift_m: f64,
    /// This step's baro white noise, m.
    baro_white_m: f64,
    /// GPS position error north, east, down, m.
    pub gps_err_ned_m: [f64; 3],
    /// This step's GPS velocity noise NED, m/s.
    gps_vel_err_mps: [f64; 3],
    /// This step's airspeed noise, m/s.
    airspeed_err_mps: f64,
    /// This step's roll, pitch, yaw noise, rad.
    attitude_err_rad: [f64; 3],
    /// This step's rangefinder noise, m.
    range_err_m: f64,
    /// The EKF-like wind estimate, NED velocity of the air (north, east), m/s; `None` until
    /// the first step (then it starts at the truth).
    wind_est_ne_mps: Option<[f64; 2]>,
}

/// The wind at the aircraft as a NED velocity of the air (north, east), m/s.
fn true_wind_ne_mps(p: &Plant) -> [f64; 2] {
    let s = p.wind_speed_mps();
    let from = p.model.wind.from_rad;
    [-s * from.cos(), -s * from.sin()]
}

impl Sensors {
    /// Build from the scenario's `[sensors]` and the run's seed.
    pub fn new(cfg: &SensorsFile, seed: u64) -> Sensors {
        Sensors {
            cfg: cfg.clone(),
            rng: ChaCha8Rng::seed_from_u64(cfg.seed ^ seed.rotate_left(29) ^ 0x5e45_0125),
            baro_drift_m: 0.0,
            baro_white_m: 0.0,
            gps_err_ned_m: [0.0; 3],
            gps_vel_err_mps: [0.0; 3],
            airspeed_err_mps: 0.0,
            attitude_err_rad: [0.0; 3],
            range_err_m: 0.0,
            wind_est_ne_mps: None,
        }
    }

    /// Advance the error processes and the wind estimate by one physics step.
    pub fn step(&mut self, p: &Plant) {
        let dt = p.dt_s;
        let c = &self.cfg;
        let mut n = [0.0; 13];
        for x in n.iter_mut() {
            *x = standard_normal(&mut self.rng);
        }
        self.baro_drift_m = gauss_markov(
            self.baro_drift_m,
            c.baro_drift_sigma_m,
            c.baro_drift_tau_s,
            dt,
            n[0],
        );
        self.baro_white_m = c.baro_noise_m * n[1];
        let gps_sigma = [
            c.gps_pos_sigma_m,
            c.gps_pos_sigma_m,
            1.5 * c.gps_pos_sigma_m,
        ];
        for k in 0..3 {
            self.gps_err_ned_m[k] = gauss_markov(
                self.gps_err_ned_m[k],
                gps_sigma[k],
                c.gps_pos_tau_s,
                dt,
                n[2 + k],
            );
            self.gps_vel_err_mps[k] = c.gps_vel_sigma_mps * n[5 + k];
            self.attitude_err_rad[k] = c.attitude_sigma_deg.to_radians() * n[8 + k];
        }
        self.airspeed_err_mps = c.airspeed_sigma_mps * n[11];
        self.range_err_m = c.rangefinder.as_ref().map(|r| r.sigma_m).unwrap_or(0.0) * n[12];
        let w = true_wind_ne_mps(p);
        let est = self.wind_est_ne_mps.get_or_insert(w);
        let k = 1.0 - (-dt / c.wind_lag_s).exp();
        est[0] += (w[0] - est[0]) * k;
        est[1] += (w[1] - est[1]) * k;
    }

    /// Baro height above home, m.
    pub fn baro_h_m(&self, p: &Plant) -> f64 {
        p.state.h_m + self.baro_drift_m + self.baro_white_m
    }

    /// GPS position north/east of home, m.
    pub fn gps_north_east_m(&self, p: &Plant) -> [f64; 2] {
        let [n, e] = p.north_east_m();
        [n + self.gps_err_ned_m[0], e + self.gps_err_ned_m[1]]
    }

    /// GPS height above home, m.
    pub fn gps_h_m(&self, p: &Plant) -> f64 {
        p.state.h_m - self.gps_err_ned_m[2]
    }

    /// GPS ground velocity NED, m/s.
    pub fn gps_velocity_ned_mps(&self, p: &Plant) -> [f64; 3] {
        let v = p.velocity_ned_mps();
        [
            v[0] + self.gps_vel_err_mps[0],
            v[1] + self.gps_vel_err_mps[1],
            v[2] + self.gps_vel_err_mps[2],
        ]
    }

    /// Equivalent airspeed, as ArduPlane's VFR_HUD reports it (the true airspeed scaled by
    /// `sqrt(rho / rho_0)` of the plant's air), m/s (never negative).
    pub fn airspeed_mps(&self, p: &Plant) -> f64 {
        let eas = dynsoar::physics::atmosphere::eas_from_tas_mps(p.state.v_mps, p.model.rho_kg_m3);
        (eas + self.airspeed_err_mps).max(0.0)
    }

    /// Roll, pitch and yaw (yaw wrapped to `(-pi, pi]`), rad: the body attitude an AHRS
    /// measures. Roll and pitch are the plant's (its roll is the bank `mu`); the yaw is the
    /// body's ([`body_yaw_rad`]), not the heading of the air velocity.
    pub fn attitude_rad(&self, p: &Plant) -> [f64; 3] {
        [
            p.roll_rad + self.attitude_err_rad[0],
            p.pitch_rad + self.attitude_err_rad[1],
            wrap_pi(body_yaw_rad(p) + self.attitude_err_rad[2]),
        ]
    }

    /// WIND: (direction the wind comes FROM, deg in `(-180, 180]`, speed m/s).
    pub fn wind(&self, p: &Plant) -> (f64, f64) {
        match self.cfg.wind {
            WindMessage::Exact => (
                wrap_pi(p.model.wind.from_rad).to_degrees(),
                p.wind_speed_mps(),
            ),
            WindMessage::Ekf => {
                let w = self.wind_est_ne_mps.unwrap_or_else(|| true_wind_ne_mps(p));
                let s = (w[0] * w[0] + w[1] * w[1]).sqrt();
                let from = if s > 1e-9 {
                    (-w[1]).atan2(-w[0])
                } else {
                    p.model.wind.from_rad
                };
                (wrap_pi(wrap_2pi(from)).to_degrees(), s)
            }
        }
    }

    /// The rangefinder reading, m (`None` without a rangefinder); out of range reads
    /// `max_range_m + 0.01`.
    pub fn rangefinder_m(&self, p: &Plant) -> Option<f64> {
        let r = self.cfg.rangefinder.as_ref()?;
        let out = r.max_range_m + 0.01;
        let tilt_cos = p.roll_rad.cos() * p.pitch_rad.cos();
        if tilt_cos < RANGEFINDER_TILT_MAX_RAD.cos() {
            return Some(out);
        }
        let d = p.state.h_m / tilt_cos + self.range_err_m;
        Some(if d < r.min_range_m || d > r.max_range_m {
            out
        } else {
            d
        })
    }
}

/// The body's true yaw, rad: the heading of the body `x` axis, `~alpha sin(mu)` off the air
/// velocity's heading ([`dynsoar::physics::attitude::body_euler_rad`], with the angle of
/// attack that the plant's pitch gives at its flight-path angle and bank).
pub fn body_yaw_rad(p: &Plant) -> f64 {
    use dynsoar::physics::attitude::{alpha_from_pitch, body_euler_rad};
    let gamma = p.state.gamma_rad;
    let alpha = alpha_from_pitch(p.pitch_rad, gamma, p.roll_rad);
    body_euler_rad(gamma, p.yaw_rad(), p.roll_rad, alpha)[2]
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]
    use super::*;
    use dynsoar::config::scenario::RangefinderFile;

    fn plant() -> Plant {
        let path = dynsoar::config::repo_params_dir().join("sitl/paper_dusk.toml");
        let sc = dynsoar::config::scenario::load(&path).unwrap();
        let af = sc.load_aircraft(&path).unwrap();
        Plant::new(&sc, &af.aircraft(), af.power_system.battery_wh, 0)
    }

    #[test]
    fn perfect_sensors_report_the_plant() {
        let mut p = plant();
        let mut s = Sensors::new(&SensorsFile::default(), 3);
        for _ in 0..10 {
            s.step(&p);
        }
        assert_eq!(s.baro_h_m(&p), p.state.h_m);
        let eas = s.airspeed_mps(&p);
        assert!((eas * eas * 1.225 - p.model.rho_kg_m3 * p.state.v_mps.powi(2)).abs() < 1e-9);
        assert_eq!(s.gps_north_east_m(&p), p.north_east_m());
        let (_, v) = s.wind(&p);
        assert_eq!(v, p.wind_speed_mps());
        assert!(s.rangefinder_m(&p).is_none());
        p.state.h_m = 5.0;
        assert_eq!(s.baro_h_m(&p), 5.0);
    }

    #[test]
    fn the_wind_triangle_on_the_reported_attitude_recovers_the_wind_in_a_banked_climb() {
        use dynsoar::physics::attitude::{alpha_from_pitch, body_euler_rad};
        use dynsoar::runtime::companion::wind_estimate::{wind_triangle, TriangleInput};
        let mut p = plant();
        let s = Sensors::new(&SensorsFile::default(), 0);
        for &(gamma, mu, alpha) in &[(0.0, 1.05, 0.15), (0.35, -0.9, 0.12), (-0.4, 0.7, 0.1)] {
            p.state.gamma_rad = gamma;
            p.state.h_m = 12.0;
            p.roll_rad = mu;
            p.pitch_rad = body_euler_rad(gamma, p.yaw_rad(), mu, alpha)[1];
            assert!((alpha_from_pitch(p.pitch_rad, gamma, mu) - alpha).abs() < 1e-9);
            let [roll, pitch, yaw] = s.attitude_rad(&p);
            // The reported yaw is the body's, several degrees off the velocity's heading.
            let off = dynsoar::physics::frames::wrap_pi(yaw - p.yaw_rad());
            assert!(off.abs() > 0.5 * alpha * mu.sin().abs(), "yaw offset {off}");
            let (w, _) = wind_triangle(&TriangleInput {
                v_ground_ned_mps: s.gps_velocity_ned_mps(&p),
                eas_mps: s.airspeed_mps(&p),
                alt_msl_m: 100.0 + p.state.h_m,
                roll_rad: roll,
                pitch_rad: pitch,
                yaw_rad: yaw,
            })
            .unwrap();
            let truth = true_wind_ne_mps(&p);
            let err = (w[0] - truth[0]).hypot(w[1] - truth[1]);
            // 0.02-0.10 m/s: the roll is the bank, and the body's Euler roll differs by
            // ~alpha sin(mu) sin(gamma). With the velocity's heading as yaw it is ~1.8 m/s.
            assert!(
                err < 0.15,
                "{gamma} {mu} {alpha}: wind {w:?} against {truth:?}"
            );
        }
    }

    #[test]
    fn the_ekf_wind_lags_a_height_change_and_then_converges() {
        let mut p = plant();
        let cfg = SensorsFile {
            wind: WindMessage::Ekf,
            wind_lag_s: 15.0,
            ..SensorsFile::default()
        };
        let mut s = Sensors::new(&cfg, 0);
        p.state.h_m = 40.0;
        s.step(&p);
        let (_, v40) = s.wind(&p);
        assert!((v40 - p.wind_speed_mps()).abs() < 1e-9);
        // Descend to 5 m at once: the estimate still reports about the 40 m wind.
        p.state.h_m = 5.0;
        let truth = p.wind_speed_mps();
        assert!(truth < v40 - 1.0, "{truth} vs {v40}");
        for _ in 0..100 {
            s.step(&p);
        }
        let (dir, v1) = s.wind(&p);
        assert!(v1 > truth + 0.8 * (v40 - truth), "{v1} after 1 s");
        assert!(dir.abs() < 1e-6, "{dir}");
        // Five time constants later it has converged.
        for _ in 0..(75 * 100) {
            s.step(&p);
        }
        let (_, v2) = s.wind(&p);
        assert!((v2 - truth).abs() < 0.01 * (v40 - truth), "{v2} vs {truth}");
    }

    #[test]
    fn noise_has_the_configured_spread_and_is_seeded() {
        let p = plant();
        let cfg = SensorsFile {
            airspeed_sigma_mps: 0.5,
            baro_drift_sigma_m: 2.0,
            baro_drift_tau_s: 10.0,
            ..SensorsFile::default()
        };
        let run = |seed| {
            let mut s = Sensors::new(&cfg, seed);
            let (mut a2, mut b2) = (0.0, 0.0);
            let n = 200_000;
            for _ in 0..n {
                s.step(&p);
                let eas = dynsoar::physics::atmosphere::eas_from_tas_mps(
                    p.state.v_mps,
                    p.model.rho_kg_m3,
                );
                a2 += (s.airspeed_mps(&p) - eas).powi(2);
                b2 += s.baro_drift_m.powi(2);
            }
            (
                (a2 / n as f64).sqrt(),
                (b2 / n as f64).sqrt(),
                s.baro_drift_m,
            )
        };
        let (a, b, last) = run(1);
        assert!((a - 0.5).abs() < 0.01, "airspeed sigma {a}");
        assert!((b - 2.0).abs() < 0.3, "baro drift sigma {b}");
        assert_eq!(run(1).2, last);
        assert_ne!(run(2).2, last);
    }

    #[test]
    fn the_rangefinder_reads_slant_range_and_out_of_range() {
        let mut p = plant();
        let cfg = SensorsFile {
            rangefinder: Some(RangefinderFile {
                max_range_m: 30.0,
                min_range_m: 0.2,
                sigma_m: 0.0,
                interval_s: 0.1,
            }),
            ..SensorsFile::default()
        };
        let s = Sensors::new(&cfg, 0);
        p.state.h_m = 10.0;
        p.roll_rad = 0.5;
        p.pitch_rad = 0.1;
        let d = s.rangefinder_m(&p).unwrap();
        assert!((d - 10.0 / (0.5f64.cos() * 0.1f64.cos())).abs() < 1e-9);
        p.state.h_m = 35.0;
        assert_eq!(s.rangefinder_m(&p), Some(30.01));
        p.state.h_m = 10.0;
        p.roll_rad = 1.2;
        assert_eq!(s.rangefinder_m(&p), Some(30.01));
    }
}
