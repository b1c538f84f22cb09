//! The documented relation between the point-mass controls of eq. 7 (`mu`, `C_L`) and the
//! attitude an autopilot flies (roll, pitch), shared by the companion (plan -> attitude
//! targets) and the SITL plant (attitude -> `C_L`).
//!
//! With no sideslip the body `x` axis is the velocity direction rotated by the angle of
//! attack `alpha` toward the lift direction, and the lift direction is the velocity normal
//! banked by `mu`. Its elevation is the pitch angle:
//!
//! $$ \sin\theta = \sin\gamma\cos\alpha + \cos\gamma\cos\mu\sin\alpha $$
//!
//! The roll angle is taken equal to the bank `mu` (exact for `alpha = 0`; the body's Euler
//! roll differs by about `alpha sin(mu) sin(gamma)` plus order `alpha^2`, 2-3 deg in a steep
//! banked climb, inside an autopilot's roll tracking). The lift
//! coefficient follows the linear lift curve `C_L = a (alpha - alpha_0)`.
//!
//! # The body attitude an AHRS reports
//! The body's yaw is *not* the heading of the air velocity: with the nose raised by `alpha`
//! toward a lift direction banked by `mu`, the body `x` axis points `~alpha sin(mu)` off the
//! velocity's heading (first order in `alpha`; 7 deg at 60 deg of bank and
//! `alpha` = 0.15 rad). [`body_euler_rad`] gives the exact ZYX Euler angles of the body
//! (NED), the attitude an autopilot's AHRS measures, from which an air-velocity
//! reconstruction `V (cos(alpha) x_b + sin(alpha) z_b)` returns the velocity exactly.

use super::dynamics::Aircraft;

/// Attitude `(roll, pitch)` in rad for a flight-path angle `gamma`, bank `mu` and lift
/// coefficient `cl` (inverting the linear lift curve).
pub fn attitude_from_controls(ac: &Aircraft, gamma_rad: f64, mu_rad: f64, cl: f64) -> (f64, f64) {
    let alpha = cl / ac.lift_slope_per_rad + ac.alpha_zero_lift_rad;
    let s = gamma_rad.sin() * alpha.cos() + gamma_rad.cos() * mu_rad.cos() * alpha.sin();
    (mu_rad, s.clamp(-1.0, 1.0).asin())
}

/// Angle of attack (rad) that gives pitch `theta` at flight-path angle `gamma` and bank `mu`.
pub fn alpha_from_pitch(pitch_rad: f64, gamma_rad: f64, mu_rad: f64) -> f64 {
    let a = gamma_rad.sin();
    let b = gamma_rad.cos() * mu_rad.cos();
    let r = (a * a + b * b).sqrt();
    if r < 1e-9 {
        return 0.0;
    }
    let phi0 = a.atan2(b);
    (pitch_rad.sin() / r).clamp(-1.0, 1.0).asin() - phi0
}

/// Lift coefficient from the attitude: `C_L = a (alpha - alpha_0)`, not clamped.
pub fn cl_from_attitude(ac: &Aircraft, pitch_rad: f64, gamma_rad: f64, mu_rad: f64) -> f64 {
    ac.lift_slope_per_rad
        * (alpha_from_pitch(pitch_rad, gamma_rad, mu_rad) - ac.alpha_zero_lift_rad)
}

/// Body attitude `[roll, pitch, yaw]` (ZYX Euler angles, body FRD to NED, rad) of an
/// aircraft whose air velocity has flight-path angle `gamma` and true heading `chi` (both
/// NED: `gamma` positive up, `chi` clockwise from north), banked by `mu` (positive right
/// wing down) about the velocity, at angle of attack `alpha` and no sideslip.
///
/// With the velocity direction `x_v`, the lift direction `l` (the velocity's upward normal
/// banked by `mu` toward the right wing): `x_b = cos(alpha) x_v + sin(alpha) l`,
/// `z_b = sin(alpha) x_v - cos(alpha) l`, `y_b = z_b x x_b`. Its pitch is the module's
/// `sin(theta)` relation; its roll differs from `mu` by about `alpha sin(mu) sin(gamma)`, its
/// yaw from `chi` by about `alpha sin(mu)`.
pub fn body_euler_rad(gamma_rad: f64, chi_rad: f64, mu_rad: f64, alpha_rad: f64) -> [f64; 3] {
    let (sg, cg) = gamma_rad.sin_cos();
    let (sc, cc) = chi_rad.sin_cos();
    let (sm, cm) = mu_rad.sin_cos();
    let (sa, ca) = alpha_rad.sin_cos();
    let xv = [cg * cc, cg * sc, -sg];
    // Upward normal of the velocity in its vertical plane, and the right wing's direction.
    let up = [-sg * cc, -sg * sc, -cg];
    let right = [-sc, cc, 0.0];
    let l: [f64; 3] = std::array::from_fn(|k| cm * up[k] + sm * right[k]);
    let xb: [f64; 3] = std::array::from_fn(|k| ca * xv[k] + sa * l[k]);
    let zb: [f64; 3] = std::array::from_fn(|k| sa * xv[k] - ca * l[k]);
    let yb2 = zb[0] * xb[1] - zb[1] * xb[0];
    let pitch = (-xb[2]).clamp(-1.0, 1.0).asin();
    let yaw = xb[1].atan2(xb[0]);
    let roll = yb2.atan2(zb[2]);
    [roll, pitch, yaw]
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    #[test]
    fn round_trip_controls_attitude_controls() {
        let ac = Aircraft::paper();
        for &(g, m, cl) in &[
            (0.0, 0.0, 0.6),
            (0.3, 0.5, 0.9),
            (-0.6, -0.9, 0.2),
            (0.7, 1.0, 1.4),
        ] {
            let (roll, pitch) = attitude_from_controls(&ac, g, m, cl);
            assert_eq!(roll, m);
            let back = cl_from_attitude(&ac, pitch, g, roll);
            assert!((back - cl).abs() < 1e-9, "{g} {m} {cl} -> {back}");
        }
    }

    /// The body axes of ZYX Euler angles: `x_b`, `z_b` in NED.
    fn axes(e: [f64; 3]) -> ([f64; 3], [f64; 3]) {
        let (sr, cr) = e[0].sin_cos();
        let (sp, cp) = e[1].sin_cos();
        let (sy, cy) = e[2].sin_cos();
        (
            [cp * cy, cp * sy, -sp],
            [cr * sp * cy + sr * sy, cr * sp * sy - sr * cy, cr * cp],
        )
    }

    #[test]
    fn body_attitude_gives_back_the_air_velocity_and_the_pitch_relation() {
        let ac = Aircraft::paper();
        for &(g, chi, m, a) in &[
            (0.0, 0.3, 1.05, 0.15),
            (0.4, -2.0, -0.8, 0.1),
            (-0.5, 3.0, 0.6, 0.2),
            (0.2, 1.0, 0.0, 0.12),
        ] {
            let e = body_euler_rad(g, chi, m, a);
            let (xb, zb) = axes(e);
            let v: [f64; 3] = std::array::from_fn(|k| a.cos() * xb[k] + a.sin() * zb[k]);
            let xv = [g.cos() * chi.cos(), g.cos() * chi.sin(), -g.sin()];
            for k in 0..3 {
                assert!(
                    (v[k] - xv[k]).abs() < 1e-12,
                    "{g} {chi} {m} {a}: {v:?} {xv:?}"
                );
            }
            // The pitch is the module's relation; the roll is mu to order alpha (sin(gamma) + alpha).
            let cl = ac.lift_slope_per_rad * (a - ac.alpha_zero_lift_rad);
            let (_, pitch) = attitude_from_controls(&ac, g, m, cl);
            assert!((e[1] - pitch).abs() < 1e-12);
            let bound = a * (g.sin().abs() + a);
            assert!((e[0] - m).abs() <= bound, "roll {} against mu {m}", e[0]);
        }
        // Banked 60 deg at alpha 0.15 rad the yaw is several degrees off the velocity's
        // heading, toward the turn: the nose points inside it.
        let e = body_euler_rad(0.0, 0.0, 60f64.to_radians(), 0.15);
        assert!(e[2] > 0.1 && e[2] < 0.15, "yaw {}", e[2]);
    }

    #[test]
    fn level_flight_pitch_is_alpha() {
        let ac = Aircraft::paper();
        let (_, pitch) = attitude_from_controls(&ac, 0.0, 0.0, 0.55);
        assert!((pitch - (0.55 / 5.5 + ac.alpha_zero_lift_rad)).abs() < 1e-12);
    }
}
