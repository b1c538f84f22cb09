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
//! The roll angle is taken equal to the bank `mu` (exact for `alpha = 0`; the error is of
//! order `alpha^2` for a wind-axis bank, well inside an autopilot's roll tracking). The lift
//! coefficient follows the linear lift curve `C_L = a (alpha - alpha_0)`.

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

    #[test]
    fn level_flight_pitch_is_alpha() {
        let ac = Aircraft::paper();
        let (_, pitch) = attitude_from_controls(&ac, 0.0, 0.0, 0.55);
        assert!((pitch - (0.55 / 5.5 + ac.alpha_zero_lift_rad)).abs() < 1e-12);
    }
}
