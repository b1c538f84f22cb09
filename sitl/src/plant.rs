//! The simulated aircraft: eq. 7 integrated with the library's RK4 at a fixed step in the
//! wind-aligned frame of the current wind direction, the sun from the NREL SPA ephemeris at
//! the simulated UTC time and position, the eqs. 22-25 panel power, and the battery of eq. 8.
//!
//! # Energy chain
//! The RK4 step integrates eq. 7 augmented with the power terms (eqs. 14, 20, 22), so each
//! step yields `E_sun` (mechanical equivalent, `I_1 cos<n_s,n_w>` with
//! `I_1 = I_0 S_w eta_sc eta_asc eta_m eta_T`), `E_T = int T V`, `E_wind` and `E_D = int D V`.
//! The panel's electrical output at the MPPT input is `P_panel = P_sun / (eta_m eta_T)`
//! `= I_0 S_w eta_sc eta_asc max(0, cos)`; the battery gets
//! `dE_e/dt = P_panel - P_T / (eta_m eta_T)` ([`Battery::net_charge_w`]), which is eq. 8's
//! `eta_m eta_T dE_e/dt = P_sun - P_T`.
//!
//! # Attitude to controls
//! The autopilot's roll and pitch follow their commands with a first-order lag (time
//! constant from the scenario), each step's change limited by the scenario's roll and pitch
//! rate limits. The point-mass controls are then `mu = roll`,
//! `C_L = a (alpha - alpha_0)` with `alpha` from
//! `sin(theta) = sin(gamma) cos(alpha) + cos(gamma) cos(mu) sin(alpha)`
//! ([`cl_from_attitude`]), clamped to `[cl_min, C_Lmax]`, and `T = throttle T_max`.
//!
//! # Gusts
//! An optional first-order Gauss-Markov gust `u_g` (seeded, deterministic) adds to `V_w(h)`
//! along the wind. Between steps `u_g` is constant (it moves the aircraft with the air); when
//! it changes, the ground velocity is kept and the air velocity jumps by `-du_g` (the impulse
//! the `m dV_w/dt` terms of eq. 7 describe). The same jump handles a wind change in flight.

use dynsoar::config::scenario::ScenarioFile;
use dynsoar::physics::attitude::cl_from_attitude;
use dynsoar::physics::battery::Battery;
use dynsoar::physics::dynamics::{Aircraft, Control, FlightModel, State};
use dynsoar::physics::energy::EnergyTotals;
use dynsoar::physics::ephemeris::sun_position;
use dynsoar::physics::frames::{
    enu_to_wind, paper_heading_to_true_rad, true_heading_to_paper_rad, wind_to_enu,
};
use dynsoar::physics::integrate::integrate_interval_f64;
use dynsoar::physics::sun::Sun;
use dynsoar::physics::wind::WindField;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr_normal::standard_normal;

/// Mean earth radius for the flat-earth lat/lon conversion, m.
const EARTH_RADIUS_M: f64 = 6_371_000.0;
/// Smallest airspeed the model integrates (eq. 7 divides by `V`), m/s.
const V_FLOOR_MPS: f64 = 1.0;
/// How often the ephemeris is re-evaluated, simulated s.
const SUN_UPDATE_S: f64 = 1.0;

/// Minimal standard-normal sampler (Box-Muller) so no extra crate is needed.
mod rand_distr_normal {
    use rand::Rng;
    /// One N(0, 1) sample.
    pub fn standard_normal<R: Rng>(rng: &mut R) -> f64 {
        let u1: f64 = rng.gen_range(f64::MIN_POSITIVE..1.0);
        let u2: f64 = rng.gen::<f64>();
        (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
    }
}

/// A rate limit in deg/s as rad/s; 0 (or anything not positive) means none.
fn rate_limit_rps(dps: f64) -> f64 {
    if dps > 0.0 {
        dps.to_radians()
    } else {
        f64::INFINITY
    }
}

/// What the autopilot commands each step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Actuation {
    /// Commanded roll, rad (positive right wing down).
    pub roll_rad: f64,
    /// Commanded pitch, rad (positive nose up).
    pub pitch_rad: f64,
    /// Throttle fraction 0..1.
    pub throttle: f64,
}

/// The gust process.
#[derive(Debug, Clone)]
pub struct Gust {
    /// Standard deviation, m/s.
    pub sigma_mps: f64,
    /// Correlation time, s.
    pub tau_s: f64,
    /// Current gust along the wind, m/s.
    pub u_mps: f64,
    rng: ChaCha8Rng,
}

/// Energy integrals since the start, J.
#[derive(Debug, Clone, Copy, Default, serde::Serialize)]
pub struct Totals {
    /// `int P_sun dt` (mechanical equivalent, eq. 5), J.
    pub sun_j: f64,
    /// `int P_panel dt` (electrical, MPPT input), J.
    pub panel_j: f64,
    /// `int T V dt`, J.
    pub thrust_j: f64,
    /// `int P_wind dt` (eq. 20), J.
    pub wind_j: f64,
    /// `int D V dt`, J.
    pub drag_j: f64,
    /// Kinetic energy change from gust and wind-change impulses, J.
    pub gust_j: f64,
}

/// Instantaneous values of the last step, for telemetry.
#[derive(Debug, Clone, Copy, Default)]
pub struct Instant {
    /// Lift coefficient applied (after the clamp).
    pub cl: f64,
    /// Thrust, N.
    pub thrust_n: f64,
    /// Throttle fraction applied.
    pub throttle: f64,
    /// Mechanical-equivalent solar power (eq. 22), W.
    pub sun_w: f64,
    /// Panel electrical power at the MPPT input, W.
    pub panel_w: f64,
    /// Net electrical power into the battery, W.
    pub battery_net_w: f64,
    /// Drag power, W.
    pub drag_w: f64,
    /// Roll rate, rad/s.
    pub roll_rate: f64,
    /// Pitch rate, rad/s.
    pub pitch_rate: f64,
    /// Yaw rate, rad/s.
    pub yaw_rate: f64,
}

/// Why the flight ended.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct GroundContact {
    /// Simulated time of contact, s.
    pub t_s: f64,
    /// Airspeed at contact, m/s.
    pub v_mps: f64,
    /// Flight-path angle at contact, deg.
    pub gamma_deg: f64,
}

/// The plant.
pub struct Plant {
    /// Eq. 7's model (aircraft, wind profile and direction, air).
    pub model: FlightModel,
    /// State in the wind-aligned frame of `model.wind.from_rad`, origin at home.
    pub state: State<f64>,
    /// Actual roll, rad.
    pub roll_rad: f64,
    /// Actual pitch, rad.
    pub pitch_rad: f64,
    /// Battery.
    pub battery: Battery,
    /// Battery energy at start, J.
    pub battery_start_j: f64,
    /// Mechanical energy at start (eq. 10), J.
    pub mech_start_j: f64,
    /// Energy integrals.
    pub totals: Totals,
    /// Last step's instantaneous values.
    pub now: Instant,
    /// Simulated time since start, s.
    pub t_s: f64,
    /// Fixed step, s.
    pub dt_s: f64,
    /// Unix time at `t = 0`, s.
    pub start_unix_s: f64,
    /// Home latitude, deg.
    pub home_lat_deg: f64,
    /// Home longitude, deg.
    pub home_lon_deg: f64,
    /// Home (ground) altitude AMSL, m.
    pub home_alt_m: f64,
    /// Irradiance factor.
    pub attenuation: f64,
    /// Attitude time constant, s.
    pub tau_s: f64,
    /// Largest roll rate, rad/s (infinite = no limit).
    pub roll_rate_max_rps: f64,
    /// Largest pitch rate, rad/s (infinite = no limit).
    pub pitch_rate_max_rps: f64,
    /// Lowest `C_L` the attitude produces.
    pub cl_min: f64,
    /// Gusts (sigma 0 = none).
    pub gust: Gust,
    /// Set when the aircraft touched the ground.
    pub ground: Option<GroundContact>,
    /// Panel voltage, V.
    pub panel_v: f64,
    /// Battery voltage empty/full, V.
    pub v_empty_v: f64,
    /// Battery voltage full, V.
    pub v_full_v: f64,
    /// Charge drawn from the battery, C (negative when charged).
    pub charge_drawn_c: f64,
    sun: Sun,
    sun_t_s: f64,
    last_yaw: f64,
}

impl Plant {
    /// Build from a scenario and its aircraft.
    pub fn new(sc: &ScenarioFile, aircraft: &Aircraft, battery_wh: f64, seed: u64) -> Plant {
        let mut ac = *aircraft;
        if let Some(e) = sc.solar.panel_efficiency {
            ac.solar.eta_sc = e;
            ac.solar.eta_asc = 1.0;
        }
        let wind = sc.wind_field();
        let mut model = FlightModel::new(ac, wind);
        // The ISA density of the home altitude (1 % per 100 m: a cycle's few tens of metres
        // of height change it by a fraction of that).
        model.rho_kg_m3 = dynsoar::physics::atmosphere::isa_density_kg_m3(sc.home.alt_msl_m);
        let i = &sc.initial;
        let pos_wind = enu_to_wind([i.east_m, i.north_m, 0.0], wind.from_rad);
        let state = State {
            v_mps: i.v_mps,
            psi_rad: true_heading_to_paper_rad(i.heading_deg.to_radians(), wind.from_rad),
            gamma_rad: i.gamma_deg.to_radians(),
            h_m: i.h_m,
            x_m: pos_wind[0],
            y_m: pos_wind[1],
        };
        let cap_wh = sc.battery.capacity_wh.unwrap_or(battery_wh);
        let battery =
            Battery::from_capacity_wh(cap_wh, ac.solar.eta_m, ac.solar.eta_t, sc.battery.soc);
        let (sigma, tau, gseed) = match &sc.wind.gusts {
            Some(g) => (g.sigma_mps, g.tau_s, g.seed),
            None => (0.0, 5.0, 0),
        };
        let mut p = Plant {
            model,
            state,
            roll_rad: i.roll_deg.to_radians(),
            pitch_rad: 0.0,
            battery,
            battery_start_j: battery.energy_j,
            mech_start_j: 0.0,
            totals: Totals::default(),
            now: Instant::default(),
            t_s: 0.0,
            dt_s: 1.0 / sc.sim.rate_hz,
            start_unix_s: sc.start_unix_s(),
            home_lat_deg: sc.home.lat_deg,
            home_lon_deg: sc.home.lon_deg,
            home_alt_m: sc.home.alt_msl_m,
            attenuation: sc.solar.attenuation,
            tau_s: sc.autopilot.attitude_tau_s,
            roll_rate_max_rps: rate_limit_rps(sc.autopilot.roll_rate_max_dps),
            pitch_rate_max_rps: rate_limit_rps(sc.autopilot.pitch_rate_max_dps),
            cl_min: sc.autopilot.cl_min,
            gust: Gust {
                sigma_mps: sigma,
                tau_s: tau,
                u_mps: 0.0,
                rng: ChaCha8Rng::seed_from_u64(gseed ^ seed.rotate_left(17)),
            },
            ground: None,
            panel_v: sc.battery.panel_v,
            v_empty_v: sc.battery.v_empty_v,
            v_full_v: sc.battery.v_full_v,
            charge_drawn_c: 0.0,
            sun: Sun::NONE,
            sun_t_s: f64::NEG_INFINITY,
            last_yaw: 0.0,
        };
        p.mech_start_j = p.mechanical_energy_j();
        p.pitch_rad = p.trim_pitch_rad();
        p.last_yaw = p.yaw_rad();
        p.update_sun();
        p
    }

    /// Pitch that gives level-flight lift at the current state (used at start).
    fn trim_pitch_rad(&self) -> f64 {
        let ac = &self.model.aircraft;
        let x = &self.state;
        let q_s = 0.5 * self.model.rho_kg_m3 * x.v_mps * x.v_mps * ac.wing_area_m2;
        let cl = (ac.mass_kg * self.model.g_mps2 * x.gamma_rad.cos()
            / (self.roll_rad.cos().max(0.3) * q_s))
            .clamp(0.0, ac.cl_max);
        dynsoar::physics::attitude::attitude_from_controls(ac, x.gamma_rad, self.roll_rad, cl).1
    }

    /// Eq. 10's mechanical energy `m g h + m V^2 / 2`, J.
    pub fn mechanical_energy_j(&self) -> f64 {
        self.model.mechanical_energy_j(&self.state)
    }

    /// The sun at the aircraft now (ENU, attenuated), as the plant's solar power uses it.
    pub fn sun(&self) -> Sun {
        self.sun
    }

    /// Simulated UTC, Unix s.
    pub fn unix_s(&self) -> f64 {
        self.start_unix_s + self.t_s
    }

    fn update_sun(&mut self) {
        let (lat, lon) = self.lat_lon_deg();
        self.sun = sun_position(lat, lon, self.unix_s())
            .map(|p| Sun::from_ephemeris(&p).attenuated(self.attenuation))
            .unwrap_or(Sun::NONE);
        self.sun_t_s = self.t_s;
    }

    /// Position north/east of home, m.
    pub fn north_east_m(&self) -> [f64; 2] {
        let enu = wind_to_enu(
            [self.state.x_m, self.state.y_m, 0.0],
            self.model.wind.from_rad,
        );
        [enu[1], enu[0]]
    }

    /// Latitude and longitude, deg (flat earth around home).
    pub fn lat_lon_deg(&self) -> (f64, f64) {
        self.lat_lon_at(self.north_east_m())
    }

    /// Latitude and longitude of a point north/east of home, deg (flat earth).
    pub fn lat_lon_at(&self, north_east_m: [f64; 2]) -> (f64, f64) {
        let [n, e] = north_east_m;
        let lat = self.home_lat_deg + (n / EARTH_RADIUS_M).to_degrees();
        let lon = self.home_lon_deg
            + (e / (EARTH_RADIUS_M * self.home_lat_deg.to_radians().cos())).to_degrees();
        (lat, lon)
    }

    /// Wind speed at the aircraft's height including the gust, m/s.
    pub fn wind_speed_mps(&self) -> f64 {
        self.model.wind.speed_mps(self.state.h_m.max(0.0)) + self.gust.u_mps
    }

    /// Air velocity in the wind frame `[x, y, h]`, m/s.
    fn air_velocity_wind(&self) -> [f64; 3] {
        let x = &self.state;
        let (sp, cp) = x.psi_rad.sin_cos();
        let (sg, cg) = x.gamma_rad.sin_cos();
        [x.v_mps * cg * sp, x.v_mps * cg * cp, x.v_mps * sg]
    }

    /// Ground velocity NED, m/s.
    pub fn velocity_ned_mps(&self) -> [f64; 3] {
        let mut va = self.air_velocity_wind();
        va[0] += self.wind_speed_mps();
        let enu = wind_to_enu(va, self.model.wind.from_rad);
        [enu[1], enu[0], -enu[2]]
    }

    /// True heading of the air velocity (yaw), rad in `[0, 2 pi)`.
    pub fn yaw_rad(&self) -> f64 {
        paper_heading_to_true_rad(self.state.psi_rad, self.model.wind.from_rad)
    }

    /// Set the air velocity from a wind-frame vector.
    fn set_air_velocity_wind(&mut self, va: [f64; 3]) {
        let v = (va[0] * va[0] + va[1] * va[1] + va[2] * va[2]).sqrt();
        if !v.is_finite() || v < 1e-6 {
            return;
        }
        self.state.v_mps = v.max(V_FLOOR_MPS);
        self.state.gamma_rad = (va[2] / v).clamp(-1.0, 1.0).asin();
        self.state.psi_rad = va[0].atan2(va[1]);
    }

    /// Replace the wind field (speed, profile or direction) in flight: the ground velocity
    /// and position are kept, the air velocity and the wind frame change.
    pub fn set_wind(&mut self, field: WindField) {
        let old_from = self.model.wind.from_rad;
        let ke0 = 0.5 * self.model.aircraft.mass_kg * self.state.v_mps.powi(2);
        let mut va = self.air_velocity_wind();
        va[0] += self.wind_speed_mps();
        let v_ground_enu = wind_to_enu(va, old_from);
        let pos_enu = wind_to_enu([self.state.x_m, self.state.y_m, 0.0], old_from);
        self.model.wind = field;
        let pos = enu_to_wind(pos_enu, field.from_rad);
        self.state.x_m = pos[0];
        self.state.y_m = pos[1];
        let mut va_new = enu_to_wind(v_ground_enu, field.from_rad);
        va_new[0] -= self.wind_speed_mps();
        self.set_air_velocity_wind(va_new);
        let ke1 = 0.5 * self.model.aircraft.mass_kg * self.state.v_mps.powi(2);
        self.totals.gust_j += ke1 - ke0;
    }

    /// Set the gust standard deviation (SIM_WIND_TURB), m/s.
    pub fn set_gust_sigma(&mut self, sigma_mps: f64) {
        self.gust.sigma_mps = sigma_mps.max(0.0);
    }

    /// Battery terminal voltage, V (linear in the state of charge).
    pub fn battery_voltage_v(&self) -> f64 {
        self.v_empty_v + (self.v_full_v - self.v_empty_v) * self.battery.soc()
    }

    /// Advance one fixed step with the autopilot's commands.
    pub fn step(&mut self, cmd: &Actuation) {
        let dt = self.dt_s;
        if self.ground.is_some() {
            self.t_s += dt;
            self.now.thrust_n = 0.0;
            self.now.battery_net_w = 0.0;
            return;
        }
        if self.t_s - self.sun_t_s >= SUN_UPDATE_S {
            self.update_sun();
        }
        let ac = self.model.aircraft;
        // First-order attitude response.
        let k = 1.0 - (-dt / self.tau_s).exp();
        let roll_cmd = if cmd.roll_rad.is_finite() {
            cmd.roll_rad.clamp(-ac.bank_max_rad, ac.bank_max_rad)
        } else {
            self.roll_rad
        };
        let pitch_cmd = if cmd.pitch_rad.is_finite() {
            cmd.pitch_rad
        } else {
            self.pitch_rad
        };
        let roll0 = self.roll_rad;
        let pitch0 = self.pitch_rad;
        let dr = self.roll_rate_max_rps * dt;
        let dp = self.pitch_rate_max_rps * dt;
        self.roll_rad += ((roll_cmd - self.roll_rad) * k).clamp(-dr, dr);
        self.pitch_rad += ((pitch_cmd - self.pitch_rad) * k).clamp(-dp, dp);
        let mut throttle = if cmd.throttle.is_finite() {
            cmd.throttle.clamp(0.0, 1.0)
        } else {
            0.0
        };
        if self.battery.is_empty() {
            throttle = 0.0;
        }
        let x0 = self.state;
        let mu = self.roll_rad;
        let cl =
            cl_from_attitude(&ac, self.pitch_rad, x0.gamma_rad, mu).clamp(self.cl_min, ac.cl_max);
        let u = Control {
            mu_rad: mu,
            cl,
            thrust_n: throttle * ac.thrust_max_n,
        };
        let sun_dir = self.sun.dir_wind_frame(self.model.wind.from_rad);
        let i1_w = ac.solar.i1_w(self.sun.irradiance_w_m2, ac.wing_area_m2);
        let (mut x1, e): (State<f64>, EnergyTotals) =
            integrate_interval_f64(&self.model, &x0, &u, dt, 1, sun_dir, i1_w);
        // The gust moves the aircraft with the air.
        x1.x_m += self.gust.u_mps * dt;
        let eta = ac.solar.eta_m * ac.solar.eta_t;
        let panel_j = e.sun_j / eta;
        let net_w = self.battery.net_charge_w(panel_j / dt, e.thrust_j / dt);
        let moved = self.battery.step(net_w, dt);
        let v_batt = self.battery_voltage_v();
        if v_batt > 0.0 {
            self.charge_drawn_c -= moved / v_batt;
        }
        self.totals.sun_j += e.sun_j;
        self.totals.panel_j += panel_j;
        self.totals.thrust_j += e.thrust_j;
        self.totals.wind_j += e.wind_j;
        self.totals.drag_j += e.drag_j;
        self.now = Instant {
            cl,
            thrust_n: u.thrust_n,
            throttle,
            sun_w: e.sun_j / dt,
            panel_w: panel_j / dt,
            battery_net_w: net_w,
            drag_w: e.drag_j / dt,
            roll_rate: (self.roll_rad - roll0) / dt,
            pitch_rate: (self.pitch_rad - pitch0) / dt,
            yaw_rate: 0.0,
        };
        let all_finite = x1.to_array().iter().all(|c| c.is_finite());
        if all_finite {
            self.state = x1;
        }
        if self.state.v_mps < V_FLOOR_MPS {
            self.state.v_mps = V_FLOOR_MPS;
        }
        self.state.psi_rad = dynsoar::physics::frames::wrap_pi(self.state.psi_rad);
        self.t_s += dt;
        // Gust update (exact discretisation of the Gauss-Markov process).
        if self.gust.sigma_mps > 0.0 || self.gust.u_mps != 0.0 {
            let a = (-dt / self.gust.tau_s).exp();
            let n = standard_normal(&mut self.gust.rng);
            let u_new = self.gust.u_mps * a + self.gust.sigma_mps * (1.0 - a * a).sqrt() * n;
            let du = u_new - self.gust.u_mps;
            let ke0 = 0.5 * ac.mass_kg * self.state.v_mps.powi(2);
            let mut va = self.air_velocity_wind();
            va[0] -= du;
            self.gust.u_mps = u_new;
            self.set_air_velocity_wind(va);
            self.totals.gust_j += 0.5 * ac.mass_kg * self.state.v_mps.powi(2) - ke0;
        }
        let yaw = self.yaw_rad();
        self.now.yaw_rate = dynsoar::physics::frames::wrap_pi(yaw - self.last_yaw) / dt;
        self.last_yaw = yaw;
        if self.state.h_m <= 0.0 {
            self.state.h_m = 0.0;
            self.ground = Some(GroundContact {
                t_s: self.t_s,
                v_mps: self.state.v_mps,
                gamma_deg: self.state.gamma_rad.to_degrees(),
            });
        }
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]
    use super::*;

    fn plant(name: &str) -> Plant {
        let path = dynsoar::config::repo_params_dir().join(format!("sitl/{name}.toml"));
        let sc = dynsoar::config::scenario::load(&path).unwrap();
        let af = sc.load_aircraft(&path).unwrap();
        Plant::new(&sc, &af.aircraft(), af.power_system.battery_wh, 0)
    }

    #[test]
    fn glide_in_still_air_loses_drag_energy() {
        let mut p = plant("no_wind");
        let trim = p.pitch_rad;
        for _ in 0..1000 {
            p.step(&Actuation {
                roll_rad: 0.0,
                pitch_rad: trim - 0.05,
                throttle: 0.0,
            });
        }
        let de = p.mechanical_energy_j() - p.mech_start_j;
        assert!(p.totals.drag_j > 100.0);
        assert!(
            (de + p.totals.drag_j).abs() < 1e-6 * p.totals.drag_j,
            "{de} {}",
            p.totals.drag_j
        );
    }

    #[test]
    fn wind_change_keeps_ground_velocity() {
        let mut p = plant("paper_dusk");
        let v0 = p.velocity_ned_mps();
        let ne0 = p.north_east_m();
        let mut f = p.model.wind;
        f.from_rad = 1.0;
        p.set_wind(f);
        let v1 = p.velocity_ned_mps();
        let ne1 = p.north_east_m();
        for k in 0..3 {
            assert!((v0[k] - v1[k]).abs() < 1e-9);
        }
        assert!((ne0[0] - ne1[0]).abs() < 1e-9 && (ne0[1] - ne1[1]).abs() < 1e-9);
    }
}
