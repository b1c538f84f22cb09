//! The 3-DOF point-mass dynamics of eq. 7, written once and generic over the scalar type.
//!
//! Frame: the wind-aligned paper frame of [`crate::physics`] (`x` downwind, `y` left of
//! downwind, `h` up). `psi` from `+y` toward `+x`, `gamma` positive climbing, `mu` positive
//! banking so that lift turns the aircraft toward increasing `psi`.
//!
//! $$ m\dot V = T - D - m g \sin\gamma - m \dot V_w \cos\gamma \sin\psi $$
//! $$ m V \cos\gamma\, \dot\psi = L \sin\mu - m \dot V_w \cos\psi $$
//! $$ m V \dot\gamma = L\cos\mu + m \dot V_w \sin\gamma\sin\psi - m g\cos\gamma $$
//! $$ \dot h = V\sin\gamma,\quad \dot x = V\cos\gamma\sin\psi + V_w,\quad \dot y = V\cos\gamma\cos\psi $$
//!
//! with `dV_w/dt = (dV_w/dh) dh/dt` (eq. 13).

use super::aero::lift_drag_n;
use super::constants::{G_MPS2, RHO_SEA_LEVEL_KG_M3};
use super::energy::Powers;
use super::solar::{solar_power_w, SolarChain};
use super::wind::WindField;
use super::Scalar;
use serde::{Deserialize, Serialize};

/// State `x = [V, psi, gamma, h, x, y]` of eq. 33.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct State<S> {
    /// Airspeed `V`, m/s.
    pub v_mps: S,
    /// Heading `psi`, rad (from `+y` toward `+x`).
    pub psi_rad: S,
    /// Flight-path angle `gamma`, rad (positive climbing).
    pub gamma_rad: S,
    /// Height `h` above ground, m.
    pub h_m: S,
    /// Position along the wind `x`, m.
    pub x_m: S,
    /// Position across the wind `y`, m.
    pub y_m: S,
}

impl<S: Copy> State<S> {
    /// Number of states.
    pub const NX: usize = 6;
    /// Index of `V`.
    pub const IX_V: usize = 0;
    /// Index of `psi`.
    pub const IX_PSI: usize = 1;
    /// Index of `gamma`.
    pub const IX_GAMMA: usize = 2;
    /// Index of `h`.
    pub const IX_H: usize = 3;
    /// Index of `x`.
    pub const IX_X: usize = 4;
    /// Index of `y`.
    pub const IX_Y: usize = 5;

    /// As an array in the order of eq. 33.
    pub fn to_array(&self) -> [S; 6] {
        [
            self.v_mps,
            self.psi_rad,
            self.gamma_rad,
            self.h_m,
            self.x_m,
            self.y_m,
        ]
    }

    /// From an array in the order of eq. 33.
    pub fn from_array(a: [S; 6]) -> Self {
        State {
            v_mps: a[0],
            psi_rad: a[1],
            gamma_rad: a[2],
            h_m: a[3],
            x_m: a[4],
            y_m: a[5],
        }
    }
}

/// Control `u = [mu, C_L, T]` of eq. 33.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Control<S> {
    /// Bank angle `mu`, rad.
    pub mu_rad: S,
    /// Lift coefficient `C_L`.
    pub cl: S,
    /// Thrust `T`, N.
    pub thrust_n: S,
}

impl<S: Copy> Control<S> {
    /// Number of controls.
    pub const NU: usize = 3;
    /// Index of `mu`.
    pub const IU_MU: usize = 0;
    /// Index of `C_L`.
    pub const IU_CL: usize = 1;
    /// Index of `T`.
    pub const IU_T: usize = 2;

    /// As an array `[mu, C_L, T]`.
    pub fn to_array(&self) -> [S; 3] {
        [self.mu_rad, self.cl, self.thrust_n]
    }

    /// From an array `[mu, C_L, T]`.
    pub fn from_array(a: [S; 3]) -> Self {
        Control {
            mu_rad: a[0],
            cl: a[1],
            thrust_n: a[2],
        }
    }
}

/// Aircraft parameters (Table 1 plus what a flying vehicle needs), SI units.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Aircraft {
    /// Mass `m`, kg.
    pub mass_kg: f64,
    /// Wingspan `b`, m.
    pub wing_span_m: f64,
    /// Wing area `S_w`, m^2.
    pub wing_area_m2: f64,
    /// Parasitic drag coefficient `C_D0`.
    pub cd0: f64,
    /// Induced drag factor `K_D`.
    pub k_d: f64,
    /// Maximum lift coefficient `C_Lmax`.
    pub cl_max: f64,
    /// Bank limit `mu_max`, rad.
    pub bank_max_rad: f64,
    /// Minimum airspeed allowed (stall margin), m/s.
    pub v_min_mps: f64,
    /// Maximum thrust `T_max`, N.
    pub thrust_max_n: f64,
    /// Lift-curve slope `dC_L/dalpha`, 1/rad (SITL attitude-to-`C_L` relation).
    pub lift_slope_per_rad: f64,
    /// Angle of attack at zero lift, rad (SITL).
    pub alpha_zero_lift_rad: f64,
    /// Solar chain efficiencies.
    pub solar: SolarChain,
}

impl Aircraft {
    /// Table 1 of the paper, with Table 1's solar reading (`eta_sc eta_asc = 0.16`), a 60 deg
    /// bank limit, `V_min = 7.8 m/s`, `T_max = 30 N`, and a lift slope of 5.5 /rad.
    pub fn paper() -> Aircraft {
        Aircraft {
            mass_kg: 5.443,
            wing_span_m: 4.32,
            wing_area_m2: 0.957,
            cd0: 0.017,
            k_d: 0.0192,
            cl_max: 1.5,
            bank_max_rad: 60f64.to_radians(),
            v_min_mps: 7.8,
            thrust_max_n: 30.0,
            lift_slope_per_rad: 5.5,
            alpha_zero_lift_rad: (-2.0f64).to_radians(),
            solar: SolarChain {
                eta_sc: 0.8,
                eta_asc: 0.2,
                eta_m: 0.72,
                eta_t: 0.95,
            },
        }
    }
}

/// Lift, drag and wind at a state (intermediate values of eq. 7).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Forces<S> {
    /// Lift `L`, N.
    pub lift_n: S,
    /// Drag `D`, N.
    pub drag_n: S,
    /// Wind speed `V_w(h)`, m/s.
    pub wind_mps: S,
    /// Wind gradient `dV_w/dh`, 1/s.
    pub wind_gradient_per_s: S,
}

/// Everything eq. 7 needs: the aircraft, the wind field and the air.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FlightModel {
    /// Aircraft parameters.
    pub aircraft: Aircraft,
    /// Wind field (the profile; its direction only matters outside the wind frame).
    pub wind: WindField,
    /// Air density `rho`, kg/m^3.
    pub rho_kg_m3: f64,
    /// Gravity `g`, m/s^2.
    pub g_mps2: f64,
}

impl FlightModel {
    /// Sea-level air, standard gravity.
    pub fn new(aircraft: Aircraft, wind: WindField) -> Self {
        FlightModel {
            aircraft,
            wind,
            rho_kg_m3: RHO_SEA_LEVEL_KG_M3,
            g_mps2: G_MPS2,
        }
    }

    /// Lift, drag and wind at a state and control (eqs. 1, 6).
    pub fn forces<S: Scalar>(&self, x: &State<S>, u: &Control<S>) -> Forces<S> {
        let a = &self.aircraft;
        let (lift_n, drag_n) =
            lift_drag_n(self.rho_kg_m3, a.wing_area_m2, a.cd0, a.k_d, x.v_mps, u.cl);
        let (wind_mps, wind_gradient_per_s) = self.wind.speed_and_gradient(x.h_m);
        Forces {
            lift_n,
            drag_n,
            wind_mps,
            wind_gradient_per_s,
        }
    }

    /// Eq. 7: the state rate `dx/dt` (same layout as [`State`], units per second).
    pub fn rates<S: Scalar>(&self, x: &State<S>, u: &Control<S>) -> State<S> {
        self.rates_and_forces(x, u).0
    }

    /// Eq. 7 with its intermediate forces.
    pub fn rates_and_forces<S: Scalar>(
        &self,
        x: &State<S>,
        u: &Control<S>,
    ) -> (State<S>, Forces<S>) {
        let m = self.aircraft.mass_kg;
        let g = self.g_mps2;
        let f = self.forces(x, u);
        let (sp, cp) = x.psi_rad.sin_cos();
        let (sg, cg) = x.gamma_rad.sin_cos();
        let (sm, cm) = u.mu_rad.sin_cos();
        let h_dot = x.v_mps * sg;
        // Eq. 13: dV_w/dt = dV_w/dh * dh/dt.
        let vw_dot = f.wind_gradient_per_s * h_dot;
        let v_dot = (u.thrust_n - f.drag_n) * (1.0 / m) - sg * g - vw_dot * cg * sp;
        let psi_dot = (f.lift_n * sm * (1.0 / m) - vw_dot * cp) / (x.v_mps * cg);
        let gamma_dot = (f.lift_n * cm * (1.0 / m) + vw_dot * sg * sp - cg * g) / x.v_mps;
        let rate = State {
            v_mps: v_dot,
            psi_rad: psi_dot,
            gamma_rad: gamma_dot,
            h_m: h_dot,
            x_m: x.v_mps * cg * sp + f.wind_mps,
            y_m: x.v_mps * cg * cp,
        };
        (rate, f)
    }

    /// Eqs. 14, 20, 22: the power terms at a state and control. `sun_dir` is the unit sun
    /// vector in the paper frame, `i1_w` eq. 22's `I_1`.
    pub fn powers<S: Scalar>(
        &self,
        x: &State<S>,
        u: &Control<S>,
        sun_dir: [f64; 3],
        i1_w: f64,
    ) -> Powers<S> {
        let f = self.forces(x, u);
        let m = self.aircraft.mass_kg;
        let (sp, _) = x.psi_rad.sin_cos();
        let (sg, cg) = x.gamma_rad.sin_cos();
        Powers {
            sun_w: solar_power_w(i1_w, sun_dir, x.psi_rad, x.gamma_rad, u.mu_rad),
            thrust_w: u.thrust_n * x.v_mps,
            wind_w: -(f.wind_gradient_per_s * x.v_mps * x.v_mps * sg * cg * sp * m),
            drag_w: f.drag_n * x.v_mps,
        }
    }

    /// Eq. 10: mechanical energy `m g h + m V^2 / 2`, J.
    pub fn mechanical_energy_j<S: Scalar>(&self, x: &State<S>) -> S {
        let m = self.aircraft.mass_kg;
        x.h_m * (m * self.g_mps2) + x.v_mps * x.v_mps * (0.5 * m)
    }

    /// Height of the lower wingtip above ground, eq. 36's `h - (b/2)|sin mu|`, m.
    pub fn wingtip_clearance_m(&self, h_m: f64, mu_rad: f64) -> f64 {
        h_m - 0.5 * self.aircraft.wing_span_m * mu_rad.sin().abs()
    }
}
