//! A minimal ArduPlane-like autopilot: modes, the guided loiter, SET_ATTITUDE_TARGET
//! overrides with the per-axis `GUID_TIMEOUT`, and a simple navigation/energy controller.
//!
//! # Navigation (LOITER, RTL, AUTO without a mission, GUIDED without targets)
//! A circle of radius `R` around a centre: the desired ground course is the circle tangent
//! turned toward the centre by `atan(2 (d - R) / R)`, and the lateral acceleration
//! `a = s V_g^2 / d + k_chi V_g (chi_d - chi)` is flown as the bank `atan(a / g)`, clamped to
//! `mu_max`. CIRCLE flies a constant bank for radius `R` at the current airspeed;
//! MANUAL/STABILIZE/FBWA/FBWB/CRUISE (no RC input here) hold the wings level.
//!
//! # Energy (a reduced TECS)
//! Height `h_d` and airspeed `V_d`: the flight-path target is
//! `gamma_d = clamp(k_h (h_d - h) / V, +-gamma_max)` and the thrust
//! `T = D + m g sin(gamma_d) + m k_V (V_d - V)`. When `T` leaves `[0, throttle_max T_max]`
//! the thrust saturates and the flight path follows the speed instead:
//! `sin(gamma_d) = (T - D - m k_V (V_d - V)) / (m g)`. Pitch is then the attitude whose
//! lift coefficient gives `dgamma/dt = k_gamma (gamma_d - gamma)` at the current bank
//! (eq. 7's third row, inverted with [`attitude_from_controls`]).

use crate::plant::{Actuation, Plant};
use dynsoar::config::scenario::AutopilotFile;
use dynsoar::physics::attitude::attitude_from_controls;
use dynsoar::physics::frames::wrap_pi;
use dynsoar::runtime::mav::PlaneMode;

/// Height-error gain, 1/s.
const K_H: f64 = 0.25;
/// Largest flight-path target, rad.
const GAMMA_MAX_RAD: f64 = 0.2;
/// Speed-error gain, 1/s.
const K_V: f64 = 0.3;
/// Flight-path tracking gain, 1/s.
const K_GAMMA: f64 = 1.2;
/// Course tracking gain, 1/s.
const K_CHI: f64 = 0.6;

/// A circle to fly.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Circle {
    /// Centre north of home, m.
    pub north_m: f64,
    /// Centre east of home, m.
    pub east_m: f64,
    /// Radius, m (> 0).
    pub radius_m: f64,
    /// Clockwise seen from above.
    pub clockwise: bool,
    /// Height above home, m.
    pub height_m: f64,
}

/// One overridden axis: its value and when it was last set (simulated s).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Forced {
    /// Value (rad, or throttle fraction).
    pub value: f64,
    /// Time of the last update, s.
    pub t_s: f64,
}

/// Counters of what the autopilot refused or clamped.
#[derive(Debug, Clone, Copy, Default, serde::Serialize)]
pub struct AutopilotCounters {
    /// SET_ATTITUDE_TARGET accepted.
    pub attitude_targets: u64,
    /// SET_ATTITUDE_TARGET ignored because the mode is not GUIDED.
    pub attitude_targets_not_guided: u64,
    /// SET_ATTITUDE_TARGET rejected: NaN or non-unit quaternion, thrust out of range.
    pub bad_setpoints: u64,
    /// Roll or pitch targets clamped to the limits.
    pub clamped_setpoints: u64,
    /// Axes that timed out back to the guided loiter.
    pub guided_timeouts: u64,
}

/// The autopilot state.
pub struct Autopilot {
    /// Current mode.
    pub mode: PlaneMode,
    /// Armed (the motor can run).
    pub armed: bool,
    /// Settings from the scenario.
    pub cfg: AutopilotFile,
    /// `GUID_TIMEOUT`, s.
    pub guid_timeout_s: f64,
    /// The circle of LOITER/RTL/AUTO/GUIDED.
    pub circle: Circle,
    /// The guided loiter point (GUIDED, DO_REPOSITION).
    pub guided: Circle,
    /// Overridden roll.
    pub forced_roll: Option<Forced>,
    /// Overridden pitch.
    pub forced_pitch: Option<Forced>,
    /// Overridden throttle.
    pub forced_throttle: Option<Forced>,
    /// Counters.
    pub counters: AutopilotCounters,
    /// Last commands (for telemetry).
    pub last: Actuation,
    /// Height held by the wings-level modes, m.
    hold_height_m: f64,
}

impl Autopilot {
    /// Build from the scenario's settings; the initial circle is around the start position.
    pub fn new(cfg: &AutopilotFile, plant: &Plant) -> Autopilot {
        let mode = PlaneMode::from_name(&cfg.mode).unwrap_or(PlaneMode::Loiter);
        let mut ap = Autopilot {
            mode,
            armed: cfg.armed,
            cfg: cfg.clone(),
            guid_timeout_s: cfg.guid_timeout_s,
            circle: Circle {
                north_m: 0.0,
                east_m: 0.0,
                radius_m: cfg.loiter_radius_m,
                clockwise: true,
                height_m: cfg.loiter_height_m,
            },
            guided: Circle {
                north_m: 0.0,
                east_m: 0.0,
                radius_m: cfg.loiter_radius_m,
                clockwise: true,
                height_m: cfg.loiter_height_m,
            },
            forced_roll: None,
            forced_pitch: None,
            forced_throttle: None,
            counters: AutopilotCounters::default(),
            last: Actuation {
                roll_rad: 0.0,
                pitch_rad: plant.pitch_rad,
                throttle: 0.0,
            },
            hold_height_m: plant.state.h_m,
        };
        ap.enter_mode(mode, plant);
        ap
    }

    /// Circle around the current position at the configured radius and height.
    fn circle_here(&self, plant: &Plant) -> Circle {
        let [n, e] = plant.north_east_m();
        Circle {
            north_m: n,
            east_m: e,
            radius_m: self.cfg.loiter_radius_m,
            clockwise: true,
            // ArduPlane loiters at the height where the mode was entered.
            height_m: plant.state.h_m,
        }
    }

    /// Switch mode (ArduPlane semantics for where the circle is).
    pub fn enter_mode(&mut self, mode: PlaneMode, plant: &Plant) {
        self.forced_roll = None;
        self.forced_pitch = None;
        self.forced_throttle = None;
        self.hold_height_m = plant.state.h_m;
        match mode {
            PlaneMode::Loiter => self.circle = self.circle_here(plant),
            PlaneMode::Guided => {
                if self.mode != PlaneMode::Guided {
                    self.guided = self.circle_here(plant);
                }
                self.circle = self.guided;
            }
            PlaneMode::Rtl | PlaneMode::Auto => {
                self.circle = Circle {
                    north_m: 0.0,
                    east_m: 0.0,
                    radius_m: self.cfg.loiter_radius_m,
                    clockwise: true,
                    height_m: self.cfg.loiter_height_m,
                }
            }
            _ => {}
        }
        self.mode = mode;
    }

    /// The bank limit: `roll_limit_deg` (`ROLL_LIMIT_DEG`) within the aircraft's
    /// `bank_max_deg`, rad.
    pub fn roll_limit_rad(&self, plant: &Plant) -> f64 {
        self.cfg
            .roll_limit_deg
            .to_radians()
            .min(plant.model.aircraft.bank_max_rad)
    }

    /// Set the guided loiter point (DO_REPOSITION).
    pub fn set_guided_point(&mut self, c: Circle) {
        self.guided = c;
        if self.mode == PlaneMode::Guided {
            self.circle = c;
        }
    }

    /// Handle a SET_ATTITUDE_TARGET already decoded to roll/pitch (rad) and thrust; each
    /// `Option` is `None` when the type mask says to ignore it. Returns false if ignored.
    pub fn attitude_target(
        &mut self,
        t_s: f64,
        roll_pitch: Option<(f64, f64)>,
        thrust: Option<f64>,
        bank_max_rad: f64,
    ) -> bool {
        if self.mode != PlaneMode::Guided {
            self.counters.attitude_targets_not_guided += 1;
            return false;
        }
        if let Some(th) = thrust {
            if !th.is_finite() || !(-0.001..=1.001).contains(&th) {
                self.counters.bad_setpoints += 1;
                return false;
            }
        }
        if let Some((r, p)) = roll_pitch {
            let pmin = self.cfg.pitch_min_deg.to_radians();
            let pmax = self.cfg.pitch_max_deg.to_radians();
            let rc = r.clamp(-bank_max_rad, bank_max_rad);
            let pc = p.clamp(pmin, pmax);
            if rc != r || pc != p {
                self.counters.clamped_setpoints += 1;
            }
            self.forced_roll = Some(Forced { value: rc, t_s });
            self.forced_pitch = Some(Forced { value: pc, t_s });
        }
        if let Some(th) = thrust {
            self.forced_throttle = Some(Forced {
                value: th.clamp(0.0, 1.0),
                t_s,
            });
        }
        self.counters.attitude_targets += 1;
        true
    }

    /// Whether an override is still live at `t_s`; expired ones are dropped and counted.
    fn live(slot: &mut Option<Forced>, t_s: f64, timeout_s: f64, n: &mut u64) -> Option<f64> {
        match *slot {
            Some(f) if t_s - f.t_s <= timeout_s => Some(f.value),
            Some(_) => {
                *slot = None;
                *n += 1;
                None
            }
            None => None,
        }
    }

    /// The commands for this step.
    pub fn update(&mut self, plant: &Plant) -> Actuation {
        let t = plant.t_s;
        let ac = &plant.model.aircraft;
        let x = &plant.state;
        let g = plant.model.g_mps2;
        let m = ac.mass_kg;
        let roll_limit = self.roll_limit_rad(plant);
        let throttle_max = if self.armed {
            self.cfg.throttle_max
        } else {
            0.0
        };

        // Lateral: bank command.
        let roll_nav = match self.mode {
            PlaneMode::Loiter | PlaneMode::Rtl | PlaneMode::Auto | PlaneMode::Guided => {
                self.circle_bank(plant)
            }
            PlaneMode::Circle => (x.v_mps * x.v_mps / (g * self.cfg.loiter_radius_m))
                .atan()
                .min(roll_limit),
            _ => 0.0,
        };
        let h_d = match self.mode {
            PlaneMode::Loiter | PlaneMode::Rtl | PlaneMode::Auto | PlaneMode::Guided => {
                self.circle.height_m
            }
            _ => self.hold_height_m,
        };

        // Longitudinal: reduced TECS.
        let q_s = 0.5 * plant.model.rho_kg_m3 * x.v_mps * x.v_mps * ac.wing_area_m2;
        let cl_now = plant.now.cl.max(0.05);
        let drag = q_s * (ac.cd0 + ac.k_d * cl_now * cl_now);
        let v_d = self.cfg.cruise_speed_mps.max(ac.v_min_mps * 1.1);
        let gamma_h = (K_H * (h_d - x.h_m) / x.v_mps.max(1.0)).clamp(-GAMMA_MAX_RAD, GAMMA_MAX_RAD);
        let t_req = drag + m * g * gamma_h.sin() + m * K_V * (v_d - x.v_mps);
        let t_max = throttle_max * ac.thrust_max_n;
        let (thrust, gamma_d) = if t_req >= 0.0 && t_req <= t_max {
            (t_req, gamma_h)
        } else {
            let tt = t_req.clamp(0.0, t_max);
            let s = ((tt - drag - m * K_V * (v_d - x.v_mps)) / (m * g)).clamp(-0.5, 0.5);
            (tt, s.asin().clamp(-GAMMA_MAX_RAD * 2.0, GAMMA_MAX_RAD))
        };
        let throttle_nav = if ac.thrust_max_n > 0.0 {
            thrust / ac.thrust_max_n
        } else {
            0.0
        };
        let mu = plant.roll_rad;
        let lift = m * (x.v_mps * K_GAMMA * (gamma_d - x.gamma_rad) + g * x.gamma_rad.cos())
            / mu.cos().max(0.3);
        let cl_d = (lift / q_s.max(1e-3)).clamp(0.0, ac.cl_max * 0.95);
        let pitch_nav = attitude_from_controls(ac, x.gamma_rad, mu, cl_d).1;

        // GUIDED overrides, each with its own timeout.
        let mut roll = roll_nav;
        let mut pitch = pitch_nav;
        let mut throttle = throttle_nav;
        if self.mode == PlaneMode::Guided {
            let to = self.guid_timeout_s;
            let n = &mut self.counters.guided_timeouts;
            if let Some(r) = Self::live(&mut self.forced_roll, t, to, n) {
                roll = r;
            }
            if let Some(p) = Self::live(&mut self.forced_pitch, t, to, n) {
                pitch = p;
            }
            if let Some(th) = Self::live(&mut self.forced_throttle, t, to, n) {
                throttle = if self.armed { th } else { 0.0 };
            }
        }
        let pmin = self.cfg.pitch_min_deg.to_radians();
        let pmax = self.cfg.pitch_max_deg.to_radians();
        let out = Actuation {
            roll_rad: roll.clamp(-roll_limit, roll_limit),
            pitch_rad: pitch.clamp(pmin, pmax),
            throttle: throttle.clamp(0.0, 1.0),
        };
        self.last = out;
        out
    }

    /// Bank for the circle (see the module doc).
    fn circle_bank(&self, plant: &Plant) -> f64 {
        let g = plant.model.g_mps2;
        let [n, e] = plant.north_east_m();
        let c = &self.circle;
        let (dn, de) = (n - c.north_m, e - c.east_m);
        let d = (dn * dn + de * de).sqrt().max(1e-3);
        let (rn, re) = (dn / d, de / d);
        let s = if c.clockwise { 1.0 } else { -1.0 };
        let (tn, te) = if c.clockwise { (-re, rn) } else { (re, -rn) };
        let chi_t = te.atan2(tn);
        let r = c.radius_m.max(1.0);
        let chi_d = chi_t + s * (2.0 * (d - r) / r).atan();
        let v = plant.velocity_ned_mps();
        let vg = (v[0] * v[0] + v[1] * v[1]).sqrt().max(1.0);
        let chi = v[1].atan2(v[0]);
        let near = (1.0 - ((d - r).abs() / r)).clamp(0.0, 1.0);
        let a = s * near * vg * vg / d.max(r * 0.5) + K_CHI * vg * wrap_pi(chi_d - chi);
        let lim = self.roll_limit_rad(plant);
        (a / g).atan().clamp(-lim, lim)
    }
}
