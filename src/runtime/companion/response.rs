//! The measured response of the aircraft being flown, and the pull-out it allows.
//!
//! # Attitude response (identified online)
//! Each axis (roll, pitch) is modelled as a first-order lag with a rate limit,
//!
//! $$ \dot\theta = \mathrm{clamp}\big((\theta_c - \theta)/\tau,\; \pm\dot\theta_{max}\big) $$
//!
//! where `theta_c` is the target the companion sent *as the autopilot applies it* (clipped
//! to the autopilot's own attitude limits). From each pair of consecutive ATTITUDE samples,
//! `y = dtheta/dt` and `x = theta_c - theta` (the target in force over the interval):
//! - `1/tau` is the forgetting least-squares slope `sum(x y) / sum(x^2)` over the samples
//!   with `|x| <= LINEAR_ERR_RAD` (the linear region);
//! - `rate_max` is a forgetting mean of `|y|` over the samples with `|x| > LINEAR_ERR_RAD`
//!   whose rate is below 0.8 of the linear response `|x| / tau` (where a rate limit binds)
//!   and whose target held still over the last three samples (over a late or lossy link a
//!   target the autopilot has not got yet looks like a slow response), but never below the
//!   fastest rate seen toward a large error (forgotten slowly: no limit lies below a rate
//!   the aircraft flew); none such: no rate limit.
//!
//! # Load-factor response
//! The lift this airframe actually produces against the aircraft model's: from eq. 7's
//! vertical-plane equation (the wind-gradient term, a few per cent of `g` in a cycle, is
//! neglected), the measured `L cos(mu) / m = V dgamma/dt + g cos(gamma)` against the model's
//! `q S C_L(alpha) cos(mu) / m` with `alpha` from the attitude
//! ([`crate::physics::attitude::alpha_from_pitch`]); the factor `k_L` is the forgetting
//! least-squares ratio, limited to `0.5..1.3`.
//!
//! # Pull-out prediction
//! [`pull_out_min_height_m`] integrates the recovery the companion commands
//! ([`super::tracker::recovery_setpoint`]: wings level, the pitch of `0.9 C_Lmax` on the
//! path ahead, full throttle) through this response: roll and pitch follow their targets
//! with the identified `tau` and rate limit, the pitch target is clipped to the autopilot's
//! pitch limits, the lift is `k_L` times the model's (at most `C_Lmax`), and the point mass
//! of eq. 7 in the vertical plane (no wind gradient) climbs out. The lowest height reached
//! is the prediction. Until identified, the configured time constant, no rate limit and
//! `k_L = 1` are used.

use crate::physics::attitude::{alpha_from_pitch, attitude_from_controls};
use crate::physics::dynamics::Aircraft;

/// Tracking error below which an axis is taken to respond linearly, rad.
pub const LINEAR_ERR_RAD: f64 = 0.15;
/// Forgetting per large-error sample of the fastest rate seen (a half-life of about 700
/// samples, half a minute at 25 Hz).
pub const PEAK_FORGETTING: f64 = 0.999;
/// Weighted samples (seconds of flight with excitation) before an axis counts as
/// identified.
pub const MIN_SAMPLES: f64 = 50.0;

/// The attitude limits the autopilot enforces, rad.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AttitudeLimits {
    /// Largest roll magnitude.
    pub roll_max_rad: f64,
    /// Lowest pitch (negative).
    pub pitch_min_rad: f64,
    /// Highest pitch.
    pub pitch_max_rad: f64,
}

impl AttitudeLimits {
    /// No limits beyond what an attitude target can say.
    pub const NONE: AttitudeLimits = AttitudeLimits {
        roll_max_rad: 1.5,
        pitch_min_rad: -1.5,
        pitch_max_rad: 1.5,
    };

    /// `(roll, pitch)` clipped to the limits.
    pub fn clip(&self, roll_rad: f64, pitch_rad: f64) -> (f64, f64) {
        (
            roll_rad.clamp(-self.roll_max_rad, self.roll_max_rad),
            pitch_rad.clamp(
                self.pitch_min_rad,
                self.pitch_max_rad.max(self.pitch_min_rad),
            ),
        )
    }
}

#[derive(Debug, Clone, Default)]
struct Axis {
    sxx: f64,
    sxy: f64,
    n_lin: f64,
    rate_sum: f64,
    rate_n: f64,
    /// The fastest rate seen toward a large error, forgotten slowly, rad/s.
    peak: f64,
}

impl Axis {
    /// One interval: `x` the error to the target sent last, `x_before` the errors to the
    /// targets of the samples before it (None: not known), `y` the rate.
    fn add(&mut self, x: f64, x_before: [Option<f64>; 2], y: f64, l: f64, default_tau_s: f64) {
        if x.abs() <= LINEAR_ERR_RAD {
            self.sxx = l * self.sxx + x * x;
            self.sxy = l * self.sxy + x * y;
            // Excitation: count samples with a real error only.
            self.n_lin = l * self.n_lin + (x.abs() / 0.02).min(1.0);
        } else {
            // A large error: the rate is limited when it is well below the linear
            // response's `|x| / tau`. Over a late or lossy link the autopilot may still hold
            // an earlier target, and a target it has not got looks like a slow response:
            // only a target that held still over the last three samples (moved by less
            // than a quarter of the error) counts.
            // No limit lies below a rate this aircraft was seen to fly.
            if y * x > 0.0 {
                self.peak = y.abs().max(self.peak * PEAK_FORGETTING);
            }
            let [Some(x1), Some(x2)] = x_before else {
                return;
            };
            let steady = [x1, x2]
                .iter()
                .all(|&xb| xb * x > 0.0 && (x - xb).abs() <= 0.25 * x.abs());
            if !steady {
                return;
            }
            let tau = self.tau_s().unwrap_or(default_tau_s).max(0.02);
            if y.abs() < 0.8 * x.abs() / tau && y * x > 0.0 {
                self.rate_sum = l * self.rate_sum + y.abs();
                self.rate_n = l * self.rate_n + 1.0;
            }
        }
    }

    fn tau_s(&self) -> Option<f64> {
        if self.n_lin < MIN_SAMPLES || self.sxx <= 1e-12 {
            return None;
        }
        let inv = self.sxy / self.sxx;
        (inv > 1e-3).then(|| (1.0 / inv).clamp(0.02, 5.0))
    }

    fn rate_max(&self) -> Option<f64> {
        (self.rate_n >= 10.0).then(|| (self.rate_sum / self.rate_n).max(self.peak).max(0.05))
    }
}

/// What has been identified of this aircraft's response.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Response {
    /// Roll time constant, s.
    pub roll_tau_s: f64,
    /// Pitch time constant, s.
    pub pitch_tau_s: f64,
    /// Roll rate limit, rad/s (infinite when none was seen).
    pub roll_rate_max: f64,
    /// Pitch rate limit, rad/s (infinite when none was seen).
    pub pitch_rate_max: f64,
    /// Lift factor `k_L` (measured over model).
    pub lift_factor: f64,
    /// Whether `tau` comes from the measurement (both axes) rather than the setting.
    pub identified: bool,
}

impl Response {
    /// The assumed response before any measurement: the configured time constant.
    pub fn assumed(tau_s: f64) -> Response {
        Response {
            roll_tau_s: tau_s,
            pitch_tau_s: tau_s,
            roll_rate_max: f64::INFINITY,
            pitch_rate_max: f64::INFINITY,
            lift_factor: 1.0,
            identified: false,
        }
    }
}

/// Online identification of the attitude and load-factor response.
#[derive(Debug, Clone)]
pub struct ResponseId {
    forgetting: f64,
    default_tau_s: f64,
    roll: Axis,
    pitch: Axis,
    lift_mm: f64,
    lift_mp: f64,
    lift_n: f64,
    last: Option<(f64, f64, f64, f64, f64)>,
    /// The (clipped) targets of the two samples before.
    last_cmd: [Option<(f64, f64)>; 2],
}

/// One sample for the identification: the measured state at flight time `t_s` and the
/// target in force (as sent, before the autopilot's clipping).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ResponseSample {
    /// Flight time, s.
    pub t_s: f64,
    /// Measured roll, rad.
    pub roll_rad: f64,
    /// Measured pitch, rad.
    pub pitch_rad: f64,
    /// True airspeed, m/s.
    pub airspeed_mps: f64,
    /// Air density, kg/m^3.
    pub rho_kg_m3: f64,
    /// Climb rate, m/s.
    pub climb_mps: f64,
    /// Target roll, rad (None: no target in force, e.g. the autopilot's own navigation).
    pub roll_cmd_rad: Option<f64>,
    /// Target pitch, rad.
    pub pitch_cmd_rad: Option<f64>,
}

impl ResponseId {
    /// A new identification forgetting `forgetting` per sample, with `default_tau_s`
    /// until identified.
    pub fn new(forgetting: f64, default_tau_s: f64) -> Self {
        ResponseId {
            forgetting,
            default_tau_s,
            roll: Axis::default(),
            pitch: Axis::default(),
            lift_mm: 0.0,
            lift_mp: 0.0,
            lift_n: 0.0,
            last: None,
            last_cmd: [None; 2],
        }
    }

    /// Add one sample; targets are clipped to `limits` (what the autopilot applies).
    pub fn add(&mut self, ac: &Aircraft, g_mps2: f64, limits: &AttitudeLimits, s: &ResponseSample) {
        let vals = [s.t_s, s.roll_rad, s.pitch_rad, s.airspeed_mps, s.climb_mps];
        if vals.iter().any(|v| !v.is_finite()) || s.airspeed_mps < 3.0 {
            self.last = None;
            return;
        }
        let gamma = (s.climb_mps / s.airspeed_mps).clamp(-1.0, 1.0).asin();
        let prev = self
            .last
            .replace((s.t_s, s.roll_rad, s.pitch_rad, gamma, s.airspeed_mps));
        let Some((t0, r0, p0, g0, v0)) = prev else {
            return;
        };
        let dt = s.t_s - t0;
        if !(0.005..=0.2).contains(&dt) {
            return;
        }
        let l = self.forgetting;
        let cmd = match (s.roll_cmd_rad, s.pitch_cmd_rad) {
            (Some(rc), Some(pc)) => Some(limits.clip(rc, pc)),
            _ => None,
        };
        let before = self.last_cmd;
        self.last_cmd = [cmd, before[0]];
        if let Some((rc, pc)) = cmd {
            self.roll.add(
                rc - r0,
                before.map(|b| b.map(|b| b.0 - r0)),
                (s.roll_rad - r0) / dt,
                l,
                self.default_tau_s,
            );
            self.pitch.add(
                pc - p0,
                before.map(|b| b.map(|b| b.1 - p0)),
                (s.pitch_rad - p0) / dt,
                l,
                self.default_tau_s,
            );
        }
        // Load factor in the vertical plane, at the interval's midpoint.
        let v = 0.5 * (v0 + s.airspeed_mps);
        let gm = 0.5 * (g0 + gamma);
        let mu = 0.5 * (r0 + s.roll_rad);
        let th = 0.5 * (p0 + s.pitch_rad);
        let meas = v * (gamma - g0) / dt + g_mps2 * gm.cos();
        let alpha = alpha_from_pitch(th, gm, mu);
        let cl = (ac.lift_slope_per_rad * (alpha - ac.alpha_zero_lift_rad)).min(ac.cl_max);
        let q_s = 0.5 * s.rho_kg_m3 * v * v * ac.wing_area_m2;
        let model = q_s * cl * mu.cos() / ac.mass_kg;
        if meas.is_finite() && model.is_finite() && model.abs() > 0.3 * g_mps2 {
            self.lift_mm = l * self.lift_mm + model * model;
            self.lift_mp = l * self.lift_mp + model * meas;
            self.lift_n = l * self.lift_n + 1.0;
        }
    }

    /// The response as identified so far (the configured values where not yet).
    pub fn response(&self) -> Response {
        let (rt, pt) = (self.roll.tau_s(), self.pitch.tau_s());
        let lift_factor = if self.lift_n >= MIN_SAMPLES && self.lift_mm > 0.0 {
            (self.lift_mp / self.lift_mm).clamp(0.5, 1.3)
        } else {
            1.0
        };
        Response {
            roll_tau_s: rt.unwrap_or(self.default_tau_s),
            pitch_tau_s: pt.unwrap_or(self.default_tau_s),
            roll_rate_max: self.roll.rate_max().unwrap_or(f64::INFINITY),
            pitch_rate_max: self.pitch.rate_max().unwrap_or(f64::INFINITY),
            lift_factor,
            identified: rt.is_some() && pt.is_some(),
        }
    }
}

/// The state a pull-out starts from.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PullOutStart {
    /// Height, m.
    pub h_m: f64,
    /// True airspeed, m/s.
    pub airspeed_mps: f64,
    /// Air density, kg/m^3.
    pub rho_kg_m3: f64,
    /// Climb rate, m/s.
    pub climb_mps: f64,
    /// Roll, rad.
    pub roll_rad: f64,
    /// Pitch, rad.
    pub pitch_rad: f64,
}

/// Lowest height of the recovery started now, simulated through the measured response
/// (see the module documentation), m. The current height when already climbing.
pub fn pull_out_min_height_m(
    ac: &Aircraft,
    g_mps2: f64,
    resp: &Response,
    limits: &AttitudeLimits,
    s: &PullOutStart,
) -> f64 {
    let vals = [s.h_m, s.airspeed_mps, s.climb_mps, s.roll_rad, s.pitch_rad];
    if vals.iter().any(|v| !v.is_finite()) {
        return f64::NEG_INFINITY;
    }
    if s.climb_mps >= 0.0 {
        return s.h_m;
    }
    let dt = 0.02;
    let mut v = s.airspeed_mps.max(1.0);
    let mut gamma = (s.climb_mps / v).clamp(-1.0, 1.0).asin();
    let mut h = s.h_m;
    let (mut roll, mut pitch) = (s.roll_rad, s.pitch_rad);
    let mut h_min = h;
    let cl_pull = 0.9 * ac.cl_max;
    let step_axis = |x: f64, target: f64, tau: f64, rate: f64| {
        let r = if tau > 1e-3 {
            (target - x) / tau
        } else {
            (target - x) / dt
        };
        x + r.clamp(-rate, rate) * dt
    };
    for _ in 0..1000 {
        // The recovery target: wings level, 0.9 C_Lmax on the path ahead, clipped.
        let ahead = gamma + resp.pitch_tau_s.max(0.0) * 0.5;
        let (_, pc) = attitude_from_controls(ac, ahead.min(0.087), 0.0, cl_pull);
        let (_, pc) = limits.clip(0.0, pc);
        roll = step_axis(roll, 0.0, resp.roll_tau_s, resp.roll_rate_max);
        pitch = step_axis(pitch, pc, resp.pitch_tau_s, resp.pitch_rate_max);
        let alpha = alpha_from_pitch(pitch, gamma, roll);
        let cl = (resp.lift_factor * ac.lift_slope_per_rad * (alpha - ac.alpha_zero_lift_rad))
            .clamp(-ac.cl_max, ac.cl_max);
        let q_s = 0.5 * s.rho_kg_m3 * v * v * ac.wing_area_m2;
        let lift = q_s * cl;
        let drag = q_s * (ac.cd0 + ac.k_d * cl * cl);
        let v_dot = (ac.thrust_max_n - drag) / ac.mass_kg - g_mps2 * gamma.sin();
        let gamma_dot = (lift * roll.cos() / ac.mass_kg - g_mps2 * gamma.cos()) / v;
        h += v * gamma.sin() * dt;
        v = (v + v_dot * dt).max(1.0);
        gamma = (gamma + gamma_dot * dt).clamp(-1.55, 1.55);
        h_min = h_min.min(h);
        if gamma >= 0.0 {
            break;
        }
    }
    h_min
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;
    use crate::physics::constants::G_MPS2;

    fn dive() -> PullOutStart {
        PullOutStart {
            h_m: 30.0,
            airspeed_mps: 18.0,
            rho_kg_m3: crate::physics::constants::RHO_SEA_LEVEL_KG_M3,
            climb_mps: -6.0,
            roll_rad: 0.6,
            pitch_rad: -0.35,
        }
    }

    #[test]
    fn pull_out_loses_height_and_a_slower_or_limited_aircraft_loses_more() {
        let ac = Aircraft::paper();
        let fast = Response::assumed(0.1);
        let slow = Response::assumed(0.8);
        let h_fast = pull_out_min_height_m(&ac, G_MPS2, &fast, &AttitudeLimits::NONE, &dive());
        let h_slow = pull_out_min_height_m(&ac, G_MPS2, &slow, &AttitudeLimits::NONE, &dive());
        assert!(h_fast < 30.0 && h_slow < h_fast, "{h_fast} {h_slow}");
        // ArduPlane's pitch limit (+25 deg is no limit here; +2 deg is).
        let tight = AttitudeLimits {
            roll_max_rad: 1.0,
            pitch_min_rad: -0.35,
            pitch_max_rad: 0.035,
        };
        let h_tight = pull_out_min_height_m(&ac, G_MPS2, &fast, &tight, &dive());
        assert!(h_tight < h_fast, "{h_tight} {h_fast}");
        // A rate-limited pitch.
        let mut limited = fast;
        limited.pitch_rate_max = 0.2;
        limited.roll_rate_max = 0.3;
        let h_lim = pull_out_min_height_m(&ac, G_MPS2, &limited, &AttitudeLimits::NONE, &dive());
        assert!(h_lim < h_fast, "{h_lim} {h_fast}");
        // Less lift than the model: more height lost.
        let mut weak = fast;
        weak.lift_factor = 0.7;
        let h_weak = pull_out_min_height_m(&ac, G_MPS2, &weak, &AttitudeLimits::NONE, &dive());
        assert!(h_weak < h_fast, "{h_weak} {h_fast}");
        // Climbing: no loss.
        let mut up = dive();
        up.climb_mps = 1.0;
        assert_eq!(
            pull_out_min_height_m(&ac, G_MPS2, &slow, &AttitudeLimits::NONE, &up),
            30.0
        );
    }

    #[test]
    fn the_simulated_pull_out_is_close_to_the_closed_form_for_the_paper_glider() {
        // The closed form of the tracker (lag tau, then 0.9 C_Lmax at once) against the
        // simulation with a fast pitch response: within a metre or two for a moderate dive.
        let ac = Aircraft::paper();
        let s = dive();
        let m = super::super::tracker::Measured {
            airspeed_mps: s.airspeed_mps,
            rho_kg_m3: crate::physics::constants::RHO_SEA_LEVEL_KG_M3,
            yaw_rad: 0.0,
            h_m: s.h_m,
            climb_mps: s.climb_mps,
            roll_rad: 0.0,
        };
        let closed = super::super::tracker::pull_out_height_m(&ac, G_MPS2, 0.25, &m);
        let mut start = s;
        start.roll_rad = 0.0;
        let sim = pull_out_min_height_m(
            &ac,
            G_MPS2,
            &Response::assumed(0.1),
            &AttitudeLimits::NONE,
            &start,
        );
        assert!((closed - sim).abs() < 2.5, "closed {closed} sim {sim}");
    }

    /// Fly a first-order, rate-limited attitude against square-wave targets and identify.
    fn fly_identify(tau: f64, rate: f64, limits: AttitudeLimits) -> Response {
        fly_identify_over_link(tau, rate, limits, 0, 0.0, 0.0)
    }

    /// [`fly_identify`] with the targets reaching the autopilot `delay` samples late, each
    /// lost with probability `loss` (the autopilot then holds the last one it got), and a
    /// sweep of amplitude `sweep_rad` (period 2.5 s) added to them, as a cycle's targets move.
    fn fly_identify_over_link(
        tau: f64,
        rate: f64,
        limits: AttitudeLimits,
        delay: usize,
        loss: f64,
        sweep_rad: f64,
    ) -> Response {
        let ac = Aircraft::paper();
        let mut sent: Vec<(f64, f64)> = Vec::new();
        let mut held = (0.0, 0.05);
        let mut seed = 0x9e37_79b9_7f4a_7c15u64;
        let mut id = ResponseId::new(0.999, 0.25);
        let (mut r, mut p) = (0.0f64, 0.05f64);
        let dt = 0.04;
        for k in 0..3000 {
            let t = k as f64 * dt;
            // Small steps (linear region) most of the time, large ones now and then.
            let big = (k / 100) % 4 == 3;
            let amp = if big { 0.6 } else { 0.1 };
            let s = if (k / 25) % 2 == 0 { 1.0 } else { -1.0 };
            let w = std::f64::consts::TAU * t / 2.5;
            let (rc, pc) = (
                s * amp + sweep_rad * w.sin(),
                0.05 + 0.5 * s * amp + 0.5 * sweep_rad * (w + 1.0).sin(),
            );
            sent.push((rc, pc));
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            let u = (seed >> 11) as f64 / ((1u64 << 53) as f64);
            let lost = u < loss;
            if let (false, Some(&got)) = (
                lost,
                sent.len().checked_sub(1 + delay).and_then(|i| sent.get(i)),
            ) {
                held = got;
            }
            let (rca, pca) = limits.clip(held.0, held.1);
            let sub = 8;
            for _ in 0..sub {
                let h = dt / sub as f64;
                r += ((rca - r) / tau).clamp(-rate, rate) * h;
                p += ((pca - p) / tau).clamp(-rate, rate) * h;
            }
            id.add(
                &ac,
                G_MPS2,
                &limits,
                &ResponseSample {
                    t_s: t + dt,
                    roll_rad: r,
                    pitch_rad: p,
                    airspeed_mps: 15.0,
                    rho_kg_m3: crate::physics::constants::RHO_SEA_LEVEL_KG_M3,
                    climb_mps: 0.0,
                    roll_cmd_rad: Some(rc),
                    pitch_cmd_rad: Some(pc),
                },
            );
        }
        id.response()
    }

    #[test]
    fn identifies_the_time_constant_and_the_rate_limit() {
        let r = fly_identify(0.5, 0.8, AttitudeLimits::NONE);
        assert!(r.identified);
        // Discrete-time bias of the finite difference: within 15 %.
        assert!((r.roll_tau_s - 0.5).abs() < 0.075, "{r:?}");
        assert!((r.pitch_tau_s - 0.5).abs() < 0.075, "{r:?}");
        assert!(r.roll_rate_max < 1.0 && r.roll_rate_max > 0.5, "{r:?}");
        // A different aircraft: a quicker one.
        let q = fly_identify(0.15, 3.0, AttitudeLimits::NONE);
        assert!(q.roll_tau_s < 0.25, "{q:?}");
    }

    #[test]
    fn a_late_and_lossy_link_does_not_look_like_a_rate_limit() {
        // 20 % of the targets lost, the rest one sample late, targets sweeping as in a
        // cycle; no rate limit.
        let r = fly_identify_over_link(0.27, 50.0, AttitudeLimits::NONE, 1, 0.2, 0.9);
        // The pitch targets swing half as far as the roll ones: it flew 2.5 rad/s at most.
        assert!(r.pitch_rate_max > 2.0 && r.roll_rate_max > 3.0, "{r:?}");
        assert!(r.pitch_tau_s < 0.27 * 1.5, "{r:?}");
        let (fast, slow) = (
            pull_out_min_height_m(
                &Aircraft::paper(),
                G_MPS2,
                &fly_identify(0.27, 50.0, AttitudeLimits::NONE),
                &AttitudeLimits::NONE,
                &dive(),
            ),
            pull_out_min_height_m(
                &Aircraft::paper(),
                G_MPS2,
                &r,
                &AttitudeLimits::NONE,
                &dive(),
            ),
        );
        assert!(
            fast - slow < 1.0,
            "pull-out {slow} m over the link, {fast} m without"
        );
    }

    #[test]
    fn clipped_targets_do_not_look_like_a_slow_response() {
        // The autopilot clips the pitch to +-0.1 rad: identified with the limits, tau is
        // still the aircraft's.
        let lim = AttitudeLimits {
            roll_max_rad: 1.0,
            pitch_min_rad: -0.1,
            pitch_max_rad: 0.1,
        };
        let r = fly_identify(0.4, 5.0, lim);
        assert!((r.pitch_tau_s - 0.4).abs() < 0.08, "{r:?}");
    }

    #[test]
    fn unidentified_uses_the_setting_and_bad_samples_are_ignored() {
        let ac = Aircraft::paper();
        let mut id = ResponseId::new(0.999, 0.3);
        let r = id.response();
        assert!(!r.identified && r.pitch_tau_s == 0.3 && r.lift_factor == 1.0);
        id.add(
            &ac,
            G_MPS2,
            &AttitudeLimits::NONE,
            &ResponseSample {
                t_s: f64::NAN,
                roll_rad: 0.0,
                pitch_rad: 0.0,
                airspeed_mps: 15.0,
                rho_kg_m3: crate::physics::constants::RHO_SEA_LEVEL_KG_M3,
                climb_mps: 0.0,
                roll_cmd_rad: Some(0.0),
                pitch_cmd_rad: Some(0.0),
            },
        );
        assert_eq!(id.response(), r);
    }
}
