//! Aerodynamics: eq. 6 lift and drag with the parabolic drag polar.

use super::Scalar;

/// Eq. 6 drag polar: `C_D = C_D0 + K_D C_L^2`.
pub fn drag_coefficient<S: Scalar>(cd0: f64, k_d: f64, cl: S) -> S {
    cl * cl * k_d + cd0
}

/// Eq. 6: dynamic pressure times wing area, `rho S_w V^2 / 2`, N per unit coefficient.
pub fn q_s<S: Scalar>(rho_kg_m3: f64, wing_area_m2: f64, v_mps: S) -> S {
    v_mps * v_mps * (0.5 * rho_kg_m3 * wing_area_m2)
}

/// Eq. 6: lift `L = rho S_w C_L V^2 / 2` and drag `D = rho S_w C_D V^2 / 2`, N.
pub fn lift_drag_n<S: Scalar>(
    rho_kg_m3: f64,
    wing_area_m2: f64,
    cd0: f64,
    k_d: f64,
    v_mps: S,
    cl: S,
) -> (S, S) {
    let qs = q_s(rho_kg_m3, wing_area_m2, v_mps);
    (qs * cl, qs * drag_coefficient(cd0, k_d, cl))
}
