//! The wind vector measured by the companion itself: the wind triangle, ground velocity
//! minus air velocity, at the state rate.
//!
//! # Wind triangle
//! $$ \mathbf{w}_{NED} = \mathbf{v}_{g,NED} - \mathbf{v}_{a,NED} $$
//!
//! - `v_g`: GLOBAL_POSITION_INT `vx, vy, vz` (cm/s, NED; the autopilot's navigation
//!   solution, so its latency is already compensated by the autopilot's filter).
//! - `v_a`: the air velocity, of magnitude the true airspeed `V_a` and direction from the
//!   body attitude (ATTITUDE roll `phi`, pitch `theta`, yaw `psi`, ZYX, body FRD to NED):
//!
//!   $$ \mathbf{v}_a = V_a (\cos\alpha\,\hat x_b + \sin\alpha\,\hat z_b) $$
//!
//! # Approximations (stated; each is a bias of the measured wind)
//! - **No sideslip** (`beta = 0`): the air velocity lies in the body `x-z` plane. True for
//!   coordinated flight (the autopilot's yaw damper / turn coordination); a sideslip `beta`
//!   gives a lateral error of about `V_a beta` (1 deg at 15 m/s is 0.26 m/s).
//! - **Angle of attack from the vertical channel.** With no vertical wind, the down
//!   component of `v_a` equals the measured `v_{g,down}`:
//!   `V_a(-sin theta cos alpha + cos phi cos theta sin alpha) = v_down`, solved for the root
//!   nearest `alpha = 0` and limited to `[-0.2, 0.4]` rad. A vertical wind `w_z` biases
//!   `alpha` by about `w_z / V_a` and the horizontal wind by `w_z sin(phi)`-order terms.
//!   Where it has no usable root (steep attitudes) [`alpha_from_vertical_rad`] gives 0; the
//!   triangle refuses the sample (below).
//! - **Conditioning.** The root's sensitivity is `d alpha / d(v_down / V_a) = 1 / c` with
//!   `c = sqrt(a^2 + b^2 - (v_down / V_a)^2)` ([`alpha_conditioning`]). In a steep banked
//!   dive `c` falls to 0.2-0.3, so a 1 % airspeed or a 0.5 deg roll error becomes a
//!   2-4 deg alpha error and a horizontal wind error of 0.5-1 m/s, all in one phase of the
//!   cycle and so at one height: a bias of the fitted `p`, not noise. A sample with
//!   `c <` [`MIN_ALPHA_CONDITIONING`] (or none) is refused. In the SITL's dusk cycle this drops
//!   9 % of the samples, the speed error's rms falls from 0.23 to 0.11 m/s, and the bias of
//!   a power-law fit of `p` from -0.025 to -0.009.
//! - **Airspeed.** VFR_HUD `airspeed` is taken as the equivalent airspeed and scaled to true
//!   airspeed with the ISA density at the GPS altitude (`sqrt(rho_0 / rho)`, 0.5 % at
//!   100 m AMSL, 3 % at 600 m). An airspeed calibration error `k` gives a wind error
//!   `k V_a` along the air velocity (it averages out over a full turn, not over a height).
//! - **Timing.** ATTITUDE and VFR_HUD are the latest received; a sample is only formed when
//!   both are younger than `max_age_s` (ATTITUDE skew at a 60 deg/s turn rate and 20 ms
//!   is 0.3 m/s at 15 m/s).
//!
//! # Filter
//! Each raw sample goes to the profile fit ([`super::profile_fit`]) with its height: the fit's
//! least squares does the averaging, and filtering before it would smear the height (a DS
//! cycle moves several metres per second). A first-order low-pass of the vector (time
//! constant `tau_s`) gives the displayed direction and speed and gates outliers: a sample
//! further than `gate_mps` from it is rejected (after the filter has settled).

use crate::physics::frames::wrap_2pi;

pub use crate::physics::atmosphere::{isa_density_ratio, tas_from_eas_mps};

/// Smallest conditioning `c` of the angle-of-attack solve of a usable sample (see the module
/// documentation).
pub const MIN_ALPHA_CONDITIONING: f64 = 0.4;

/// The angle-of-attack solve: the root of
/// `a cos(alpha) + b sin(alpha) = s` nearest zero, limited to `[-0.2, 0.4]`, with
/// `a = -sin(theta)`, `b = cos(phi) cos(theta)`, `s = v_down / V_a`, and its conditioning
/// `c = sqrt(a^2 + b^2 - s^2)` (`1 / c` is the root's sensitivity to `s`). None where there
/// is no usable root: airspeed below 1 m/s, `b < 0.3` (inverted or knife-edge), `|s| > r`.
fn alpha_solve(tas_mps: f64, roll_rad: f64, pitch_rad: f64, v_down_mps: f64) -> Option<(f64, f64)> {
    if tas_mps < 1.0 {
        return None;
    }
    let a = -pitch_rad.sin();
    let b = roll_rad.cos() * pitch_rad.cos();
    let r = a.hypot(b);
    let s = v_down_mps / tas_mps;
    if b < 0.3 || r < 1e-6 || s.abs() > r {
        return None;
    }
    // a cos x + b sin x = r sin(x + phi0), phi0 = atan2(a, b).
    let x = (s / r).asin() - a.atan2(b);
    let c = (r * r - s * s).max(0.0).sqrt();
    (x.is_finite() && c.is_finite()).then(|| (x.clamp(-0.2, 0.4), c))
}

/// Conditioning `c` of [`alpha_from_vertical_rad`]'s root (see [`alpha_solve`]); 0 where the
/// solve falls back to `alpha = 0`.
pub fn alpha_conditioning(tas_mps: f64, roll_rad: f64, pitch_rad: f64, v_down_mps: f64) -> f64 {
    alpha_solve(tas_mps, roll_rad, pitch_rad, v_down_mps).map_or(0.0, |(_, c)| c)
}

/// Angle of attack (rad) such that the air velocity along the body `x-z` plane has the
/// down component `v_down_mps` at true airspeed `tas_mps` and attitude `(roll, pitch)`:
/// root of `-sin(theta) cos(alpha) + cos(phi) cos(theta) sin(alpha) = v_down / V_a` nearest
/// zero, limited to `[-0.2, 0.4]`; 0 when ill-conditioned.
pub fn alpha_from_vertical_rad(
    tas_mps: f64,
    roll_rad: f64,
    pitch_rad: f64,
    v_down_mps: f64,
) -> f64 {
    alpha_solve(tas_mps, roll_rad, pitch_rad, v_down_mps).map_or(0.0, |(x, _)| x)
}

/// Air velocity in NED, m/s, from true airspeed, attitude (ZYX Euler, body FRD to NED) and
/// angle of attack, with no sideslip: `V_a (cos(alpha) x_b + sin(alpha) z_b)`.
pub fn air_velocity_ned(
    tas_mps: f64,
    roll_rad: f64,
    pitch_rad: f64,
    yaw_rad: f64,
    alpha_rad: f64,
) -> [f64; 3] {
    let (sr, cr) = roll_rad.sin_cos();
    let (sp, cp) = pitch_rad.sin_cos();
    let (sy, cy) = yaw_rad.sin_cos();
    let xb = [cp * cy, cp * sy, -sp];
    let zb = [cr * sp * cy + sr * sy, cr * sp * sy - sr * cy, cr * cp];
    let (sa, ca) = alpha_rad.sin_cos();
    [
        tas_mps * (ca * xb[0] + sa * zb[0]),
        tas_mps * (ca * xb[1] + sa * zb[1]),
        tas_mps * (ca * xb[2] + sa * zb[2]),
    ]
}

/// One wind-triangle measurement's inputs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TriangleInput {
    /// Ground velocity, NED, m/s.
    pub v_ground_ned_mps: [f64; 3],
    /// Indicated (equivalent) airspeed, m/s.
    pub eas_mps: f64,
    /// Altitude AMSL for the EAS -> TAS scale, m (NaN: sea level).
    pub alt_msl_m: f64,
    /// Roll, rad.
    pub roll_rad: f64,
    /// Pitch, rad.
    pub pitch_rad: f64,
    /// True yaw, rad.
    pub yaw_rad: f64,
}

/// Why a wind-triangle sample was not formed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TriangleRefusal {
    /// The inputs are unusable: non-finite, airspeed below 3 m/s, bank beyond 75 deg. The
    /// triangle is unavailable.
    Unusable,
    /// The inputs are fine but the angle of attack is ill-conditioned
    /// ([`MIN_ALPHA_CONDITIONING`]): this attitude gives no trustworthy sample, the triangle
    /// itself still works.
    IllConditioned,
}

/// The horizontal wind (NED, m/s; the direction the air moves TO) of one sample, and the
/// angle of attack used; or why there is none.
pub fn wind_triangle(i: &TriangleInput) -> Result<([f64; 2], f64), TriangleRefusal> {
    let vals = [
        i.v_ground_ned_mps[0],
        i.v_ground_ned_mps[1],
        i.v_ground_ned_mps[2],
        i.eas_mps,
        i.roll_rad,
        i.pitch_rad,
        i.yaw_rad,
    ];
    if vals.iter().any(|v| !v.is_finite()) || i.eas_mps < 3.0 || i.roll_rad.abs() > 1.31 {
        return Err(TriangleRefusal::Unusable);
    }
    let tas = tas_from_eas_mps(i.eas_mps, i.alt_msl_m);
    let alpha = match alpha_solve(tas, i.roll_rad, i.pitch_rad, i.v_ground_ned_mps[2]) {
        Some((alpha, c)) if c >= MIN_ALPHA_CONDITIONING => alpha,
        _ => return Err(TriangleRefusal::IllConditioned),
    };
    let va = air_velocity_ned(tas, i.roll_rad, i.pitch_rad, i.yaw_rad, alpha);
    let w = [i.v_ground_ned_mps[0] - va[0], i.v_ground_ned_mps[1] - va[1]];
    if w[0].is_finite() && w[1].is_finite() {
        Ok((w, alpha))
    } else {
        Err(TriangleRefusal::Unusable)
    }
}

/// Settings of the wind-vector filter.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WindVectorSettings {
    /// Low-pass time constant of the displayed vector, s.
    pub tau_s: f64,
    /// Outlier gate on a raw sample against the filtered vector, m/s.
    pub gate_mps: f64,
    /// Filter time after which the gate applies, s.
    pub settle_s: f64,
    /// Largest plausible horizontal wind, m/s.
    pub max_wind_mps: f64,
}

impl Default for WindVectorSettings {
    fn default() -> Self {
        WindVectorSettings {
            tau_s: 2.0,
            gate_mps: 6.0,
            settle_s: 3.0,
            max_wind_mps: 40.0,
        }
    }
}

/// First-order low-pass of the measured wind vector with an outlier gate.
#[derive(Debug, Clone)]
pub struct WindVector {
    set: WindVectorSettings,
    w_ned: Option<[f64; 2]>,
    last_t_s: f64,
    age_s: f64,
    accepted: u64,
    rejected: u64,
}

impl WindVector {
    /// An empty filter.
    pub fn new(set: WindVectorSettings) -> Self {
        WindVector {
            set,
            w_ned: None,
            last_t_s: f64::NAN,
            age_s: 0.0,
            accepted: 0,
            rejected: 0,
        }
    }

    /// Add a raw sample at flight time `t_s`; returns whether it passed the gate (only a
    /// passed sample should go to the profile fit).
    pub fn add(&mut self, t_s: f64, w_ned_mps: [f64; 2]) -> bool {
        let speed = w_ned_mps[0].hypot(w_ned_mps[1]);
        if !(speed.is_finite() && t_s.is_finite()) || speed > self.set.max_wind_mps {
            self.rejected += 1;
            return false;
        }
        let dt = if self.last_t_s.is_finite() {
            (t_s - self.last_t_s).clamp(0.0, 1.0)
        } else {
            0.0
        };
        match self.w_ned {
            None => {
                self.w_ned = Some(w_ned_mps);
                self.age_s = 0.0;
            }
            Some(w) => {
                let d = (w_ned_mps[0] - w[0]).hypot(w_ned_mps[1] - w[1]);
                if self.age_s >= self.set.settle_s && d > self.set.gate_mps {
                    self.rejected += 1;
                    // Still advance time so a real change is followed: the gate widens
                    // with every rejected sample's age.
                    self.last_t_s = t_s;
                    self.age_s = (self.age_s - dt).max(0.0);
                    return false;
                }
                let k = if self.set.tau_s > 0.0 {
                    1.0 - (-dt / self.set.tau_s).exp()
                } else {
                    1.0
                };
                self.w_ned = Some([
                    w[0] + k * (w_ned_mps[0] - w[0]),
                    w[1] + k * (w_ned_mps[1] - w[1]),
                ]);
                self.age_s += dt;
            }
        }
        self.last_t_s = t_s;
        self.accepted += 1;
        true
    }

    /// The filtered vector (NED, TO), m/s.
    pub fn ned_mps(&self) -> Option<[f64; 2]> {
        self.w_ned
    }

    /// Filtered speed (m/s) and FROM direction (rad clockwise from north).
    pub fn speed_from(&self) -> Option<(f64, f64)> {
        self.w_ned.map(|w| (w[0].hypot(w[1]), from_rad_of_ned(w)))
    }

    /// Flight time of the last accepted sample, s.
    pub fn last_t_s(&self) -> f64 {
        self.last_t_s
    }

    /// Samples accepted and rejected.
    pub fn counts(&self) -> (u64, u64) {
        (self.accepted, self.rejected)
    }
}

/// The FROM direction (rad clockwise from north) of a NED TO vector.
pub fn from_rad_of_ned(w_ned: [f64; 2]) -> f64 {
    wrap_2pi((-w_ned[1]).atan2(-w_ned[0]))
}

/// Which wind measurement feeds the profile fit.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum WindSource {
    /// Nothing measured yet: the configured profile.
    Configured,
    /// The companion's own wind triangle (GPS minus air velocity).
    Triangle,
    /// The autopilot's WIND / WIND_COV message (a lagged estimate that ignores height).
    Autopilot,
}

impl WindSource {
    /// Short name for STATUSTEXT and logs.
    pub fn name(self) -> &'static str {
        match self {
            WindSource::Configured => "configured",
            WindSource::Triangle => "measured GPS-air",
            WindSource::Autopilot => "autopilot WIND",
        }
    }

    /// Code for telemetry (`DS_WSRC`): 0 configured, 1 triangle, 2 autopilot.
    pub fn code(self) -> u8 {
        match self {
            WindSource::Configured => 0,
            WindSource::Triangle => 1,
            WindSource::Autopilot => 2,
        }
    }
}

/// Chooses the fit's source: the triangle while it produces samples (one within
/// `stale_s`), else the autopilot's WIND. The other source is kept as a cross-check.
#[derive(Debug, Clone)]
pub struct SourceSelector {
    stale_s: f64,
    last_triangle_s: f64,
    last_autopilot_s: f64,
    current: WindSource,
    /// Filtered autopilot WIND vector for the cross-check (NED TO), m/s.
    autopilot_ned: Option<[f64; 2]>,
}

impl SourceSelector {
    /// A selector that falls back after `stale_s` without a triangle sample.
    pub fn new(stale_s: f64) -> Self {
        SourceSelector {
            stale_s,
            last_triangle_s: f64::NEG_INFINITY,
            last_autopilot_s: f64::NEG_INFINITY,
            current: WindSource::Configured,
            autopilot_ned: None,
        }
    }

    /// The source in use.
    pub fn current(&self) -> WindSource {
        self.current
    }

    fn reselect(&mut self, t_s: f64) -> Option<WindSource> {
        let new = if t_s - self.last_triangle_s <= self.stale_s {
            WindSource::Triangle
        } else if t_s - self.last_autopilot_s <= self.stale_s.max(3.0) {
            WindSource::Autopilot
        } else {
            self.current
        };
        (new != self.current).then(|| {
            self.current = new;
            new
        })
    }

    /// A triangle sample at `t_s` passed its gate. Returns the new source if it changed.
    /// Triangle samples always go to the fit.
    pub fn on_triangle(&mut self, t_s: f64) -> Option<WindSource> {
        self.last_triangle_s = t_s;
        self.reselect(t_s)
    }

    /// An autopilot WIND sample (NED TO vector) at `t_s`. Returns `(use_for_fit, changed)`:
    /// it feeds the fit only while no triangle samples come.
    pub fn on_autopilot(&mut self, t_s: f64, w_ned_mps: [f64; 2]) -> (bool, Option<WindSource>) {
        self.last_autopilot_s = t_s;
        self.autopilot_ned = Some(match self.autopilot_ned {
            Some(w) => [
                0.8 * w[0] + 0.2 * w_ned_mps[0],
                0.8 * w[1] + 0.2 * w_ned_mps[1],
            ],
            None => w_ned_mps,
        });
        let changed = self.reselect(t_s);
        (self.current == WindSource::Autopilot, changed)
    }

    /// Re-evaluate at `t_s` without a sample (a stale triangle falls back).
    pub fn tick(&mut self, t_s: f64) -> Option<WindSource> {
        self.reselect(t_s)
    }

    /// Cross-check: the autopilot's (filtered) WIND minus the triangle's filtered vector,
    /// magnitude in m/s.
    pub fn disagreement_mps(&self, triangle_ned: Option<[f64; 2]>) -> Option<f64> {
        let (a, t) = (self.autopilot_ned?, triangle_ned?);
        Some((a[0] - t[0]).hypot(a[1] - t[1]))
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;
    use crate::physics::attitude::attitude_from_controls;
    use crate::physics::dynamics::Aircraft;

    /// A coordinated (no-sideslip) aircraft state: the air velocity along heading `chi`
    /// (course over the air) and flight-path angle `gamma`, banked `mu`, at `alpha`. The
    /// attitude that puts the air velocity at `alpha` in the body x-z plane.
    fn body_attitude(gamma: f64, chi: f64, mu: f64, alpha: f64) -> (f64, f64, f64) {
        // Wind axes: x_w along velocity; z_w = lift-down axis banked by mu.
        let xw = [
            gamma.cos() * chi.cos(),
            gamma.cos() * chi.sin(),
            -gamma.sin(),
        ];
        // Unbanked down-normal (in the vertical plane of the velocity) and the horizontal
        // right normal.
        let n0 = [
            gamma.sin() * chi.cos(),
            gamma.sin() * chi.sin(),
            gamma.cos(),
        ];
        let r0 = [-chi.sin(), chi.cos(), 0.0];
        let zw = [
            mu.cos() * n0[0] - mu.sin() * r0[0],
            mu.cos() * n0[1] - mu.sin() * r0[1],
            mu.cos() * n0[2] - mu.sin() * r0[2],
        ];
        // Body x = x_w rotated by alpha toward -z_w; body z = z_w rotated likewise.
        let (sa, ca) = alpha.sin_cos();
        let xb = [0, 1, 2].map(|k| ca * xw[k] - sa * zw[k]);
        let zb = [0, 1, 2].map(|k| sa * xw[k] + ca * zw[k]);
        let pitch = (-xb[2]).asin();
        let yaw = xb[1].atan2(xb[0]);
        // y_b = z_b x x_b; ZYX: y_b[2] = sin(roll) cos(pitch), z_b[2] = cos(roll) cos(pitch).
        let yb = [
            zb[1] * xb[2] - zb[2] * xb[1],
            zb[2] * xb[0] - zb[0] * xb[2],
            zb[0] * xb[1] - zb[1] * xb[0],
        ];
        let roll = yb[2].atan2(zb[2]);
        (roll, pitch, yaw)
    }

    #[test]
    fn triangle_recovers_the_wind_in_a_steep_banked_climb_and_dive() {
        let wind = [-6.0, 2.5];
        for &(gamma, chi, mu, alpha) in &[
            (0.0f64, 0.3f64, 0.0f64, 0.08f64),
            (0.4, 1.9, 0.7, 0.12),
            (-0.5, -2.5, -0.9, 0.05),
            (0.2, 3.0, 1.1, 0.15),
        ] {
            let v = 17.0;
            let va = [
                v * gamma.cos() * chi.cos(),
                v * gamma.cos() * chi.sin(),
                -v * gamma.sin(),
            ];
            let (roll, pitch, yaw) = body_attitude(gamma, chi, mu, alpha);
            let inp = TriangleInput {
                v_ground_ned_mps: [va[0] + wind[0], va[1] + wind[1], va[2]],
                eas_mps: v,
                alt_msl_m: 0.0,
                roll_rad: roll,
                pitch_rad: pitch,
                yaw_rad: yaw,
            };
            let (w, a) = wind_triangle(&inp).unwrap();
            assert!((a - alpha).abs() < 1e-6, "alpha {a} vs {alpha}");
            assert!(
                (w[0] - wind[0]).abs() < 1e-6 && (w[1] - wind[1]).abs() < 1e-6,
                "{w:?}"
            );
        }
    }

    #[test]
    fn an_ill_conditioned_alpha_solve_is_refused_not_used() {
        // The steep banked dive of a DS cycle (gamma -40 deg, bank 60 deg): exact inputs give
        // the wind back, but a 1 % airspeed error moves alpha by 1/c times its 0.4 deg, and
        // the wind by about twice what the same error costs in level flight. Such a sample is
        // refused.
        let wind = [-8.0, 0.0];
        let (gamma, chi, mu, alpha, v) = (-0.70f64, 1.2f64, 1.05f64, 0.15f64, 16.0f64);
        let va = [
            v * gamma.cos() * chi.cos(),
            v * gamma.cos() * chi.sin(),
            -v * gamma.sin(),
        ];
        let (roll, pitch, yaw) = body_attitude(gamma, chi, mu, alpha);
        let c = alpha_conditioning(v, roll, pitch, va[2]);
        assert!(c > 0.0 && c < MIN_ALPHA_CONDITIONING, "conditioning {c}");
        let vg = [va[0] + wind[0], va[1] + wind[1], va[2]];
        // What the solve would make of it with the 1 % error.
        let a1 = alpha_from_vertical_rad(1.01 * v, roll, pitch, vg[2]);
        let va1 = air_velocity_ned(1.01 * v, roll, pitch, yaw, a1);
        let err = (vg[0] - va1[0] - wind[0]).hypot(vg[1] - va1[1] - wind[1]);
        assert!((a1 - alpha).abs() > 0.5 * 0.01 / c, "alpha {a1} vs {alpha}");
        let (r0, p0, y0) = body_attitude(0.0, chi, 0.3, alpha);
        let va0 = air_velocity_ned(v, r0, p0, y0, alpha);
        let vg0 = [va0[0] + wind[0], va0[1] + wind[1], va0[2]];
        let a0 = alpha_from_vertical_rad(1.01 * v, r0, p0, vg0[2]);
        let va01 = air_velocity_ned(1.01 * v, r0, p0, y0, a0);
        let err_level = (vg0[0] - va01[0] - wind[0]).hypot(vg0[1] - va01[1] - wind[1]);
        assert!(
            err > 1.5 * err_level,
            "wind error {err} m/s, level {err_level} m/s"
        );
        let inp = TriangleInput {
            v_ground_ned_mps: vg,
            eas_mps: v,
            alt_msl_m: 0.0,
            roll_rad: roll,
            pitch_rad: pitch,
            yaw_rad: yaw,
        };
        assert_eq!(wind_triangle(&inp), Err(TriangleRefusal::IllConditioned));
        // Level and gently banked flight is well conditioned.
        let (r0, p0, _) = body_attitude(0.0, 0.0, 0.5, 0.08);
        assert!(alpha_conditioning(v, r0, p0, 0.0) > 0.8);
    }

    #[test]
    fn ignoring_alpha_in_a_banked_turn_would_bias_the_wind() {
        // The same case with alpha forced to zero: the error is about V alpha sin(mu).
        let (gamma, chi, mu, alpha, v) = (0.0f64, 0.0f64, 0.8f64, 0.12f64, 16.0f64);
        let (roll, pitch, yaw) = body_attitude(gamma, chi, mu, alpha);
        let va0 = air_velocity_ned(v, roll, pitch, yaw, 0.0);
        let lateral = va0[1];
        assert!(
            (lateral.abs() - v * alpha * mu.sin()).abs() < 0.2,
            "lateral {lateral}"
        );
    }

    #[test]
    fn the_plan_attitude_relation_gives_a_small_alpha_error() {
        // Attitude from the documented controls -> attitude relation (roll = mu) in level
        // flight: alpha comes back exactly.
        let ac = Aircraft::paper();
        let (roll, pitch) = attitude_from_controls(&ac, 0.0, 0.0, 0.6);
        let a = alpha_from_vertical_rad(15.0, roll, pitch, 0.0);
        assert!((a - (0.6 / ac.lift_slope_per_rad + ac.alpha_zero_lift_rad)).abs() < 1e-9);
    }

    #[test]
    fn tas_exceeds_eas_aloft() {
        assert!((tas_from_eas_mps(20.0, 0.0) - 20.0).abs() < 1e-9);
        let t = tas_from_eas_mps(20.0, 600.0);
        assert!(t > 20.5 && t < 20.7, "{t}");
        assert!(tas_from_eas_mps(20.0, f64::NAN).is_finite());
    }

    #[test]
    fn bad_inputs_give_no_sample() {
        let mut i = TriangleInput {
            v_ground_ned_mps: [10.0, 0.0, 0.0],
            eas_mps: 15.0,
            alt_msl_m: 0.0,
            roll_rad: 0.0,
            pitch_rad: 0.05,
            yaw_rad: 0.0,
        };
        assert!(wind_triangle(&i).is_ok());
        i.eas_mps = 1.0;
        assert_eq!(wind_triangle(&i), Err(TriangleRefusal::Unusable));
        i.eas_mps = f64::NAN;
        assert_eq!(wind_triangle(&i), Err(TriangleRefusal::Unusable));
        i.eas_mps = 15.0;
        i.roll_rad = 1.5;
        assert_eq!(wind_triangle(&i), Err(TriangleRefusal::Unusable));
    }

    #[test]
    fn filter_settles_and_gates_an_outlier() {
        let mut f = WindVector::new(WindVectorSettings::default());
        for k in 0..200 {
            assert!(f.add(k as f64 * 0.04, [-5.0, 1.0]));
        }
        assert!(!f.add(8.0, [20.0, 1.0]));
        assert!(!f.add(8.04, [f64::NAN, 1.0]));
        let (s, from) = f.speed_from().unwrap();
        assert!((s - 26f64.sqrt()).abs() < 1e-6);
        // FROM: the air moves to the south (and a little east), so it comes from the north
        // (a little west).
        assert!(!(0.3..=6.0).contains(&from), "{from}");
    }

    #[test]
    fn source_falls_back_to_autopilot_wind_and_returns() {
        let mut s = SourceSelector::new(1.0);
        assert_eq!(s.current(), WindSource::Configured);
        let (use_fit, ch) = s.on_autopilot(0.0, [1.0, 0.0]);
        assert!(use_fit);
        assert_eq!(ch, Some(WindSource::Autopilot));
        assert_eq!(s.on_triangle(0.5), Some(WindSource::Triangle));
        let (use_fit, ch) = s.on_autopilot(0.6, [1.0, 0.0]);
        assert!(!use_fit && ch.is_none());
        // Triangle stops (no airspeed): after 1 s the autopilot's WIND feeds the fit again.
        let (use_fit, ch) = s.on_autopilot(1.7, [1.0, 0.0]);
        assert!(use_fit);
        assert_eq!(ch, Some(WindSource::Autopilot));
        assert!((s.disagreement_mps(Some([1.0, 3.0])).unwrap() - 3.0).abs() < 1e-9);
    }
}
