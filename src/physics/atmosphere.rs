//! The ISA troposphere: air density at an altitude, and the equivalent/true airspeed scale.
//!
//! The paper flies at sea level (`rho = 1.225 kg/m^3`, [`RHO_SEA_LEVEL_KG_M3`]); a site at
//! altitude has thinner air, which raises the true airspeed of every lift coefficient and the
//! power of every cycle. The SITL plant flies in the density of its home altitude, reports
//! equivalent airspeed as an autopilot does (ArduPlane's VFR_HUD `airspeed`), and the
//! companion plans in the density at the aircraft's altitude.

use super::constants::RHO_SEA_LEVEL_KG_M3;

/// ISA density ratio `rho / rho_0` at geopotential altitude `alt_msl_m` (troposphere,
/// `(1 - L h / T_0)^(g M / (R L) - 1)`, clamped to -500..11000 m; sea level when not finite).
pub fn isa_density_ratio(alt_msl_m: f64) -> f64 {
    let a = if alt_msl_m.is_finite() {
        alt_msl_m.clamp(-500.0, 11_000.0)
    } else {
        0.0
    };
    (1.0 - 2.255_77e-5 * a).powf(4.2559)
}

/// ISA air density at `alt_msl_m`, kg/m^3.
pub fn isa_density_kg_m3(alt_msl_m: f64) -> f64 {
    RHO_SEA_LEVEL_KG_M3 * isa_density_ratio(alt_msl_m)
}

/// True airspeed from equivalent airspeed at `alt_msl_m` (ISA), m/s.
pub fn tas_from_eas_mps(eas_mps: f64, alt_msl_m: f64) -> f64 {
    tas_from_eas_in_mps(eas_mps, isa_density_kg_m3(alt_msl_m))
}

/// True airspeed of equivalent airspeed `eas_mps` in air of density `rho_kg_m3`, m/s.
pub fn tas_from_eas_in_mps(eas_mps: f64, rho_kg_m3: f64) -> f64 {
    eas_mps / (rho_kg_m3 / RHO_SEA_LEVEL_KG_M3).max(0.01).sqrt()
}

/// Equivalent airspeed of true airspeed `tas_mps` in air of density `rho_kg_m3`, m/s.
pub fn eas_from_tas_mps(tas_mps: f64, rho_kg_m3: f64) -> f64 {
    tas_mps * (rho_kg_m3 / RHO_SEA_LEVEL_KG_M3).max(0.0).sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn isa_density_matches_the_standard_table_and_round_trips_the_airspeed() {
        // ISA: 1.1117 kg/m^3 at 1000 m, 1.0066 at 2000 m, 0.7364 at 5000 m.
        assert!((isa_density_kg_m3(0.0) - 1.225).abs() < 1e-9);
        assert!((isa_density_kg_m3(1000.0) - 1.1117).abs() < 2e-3);
        assert!((isa_density_kg_m3(2000.0) - 1.0066).abs() < 2e-3);
        assert!((isa_density_kg_m3(5000.0) - 0.7364).abs() < 2e-3);
        assert_eq!(isa_density_ratio(f64::NAN), 1.0);
        let rho = isa_density_kg_m3(1900.0);
        let eas = eas_from_tas_mps(15.0, rho);
        assert!(eas < 15.0);
        assert!((tas_from_eas_mps(eas, 1900.0) - 15.0).abs() < 1e-9);
        assert!((tas_from_eas_in_mps(eas, rho) - 15.0).abs() < 1e-9);
        // The same dynamic pressure: rho V^2 = rho_0 EAS^2.
        assert!((rho * 15.0f64.powi(2) - 1.225 * eas * eas).abs() < 1e-9);
    }
}
