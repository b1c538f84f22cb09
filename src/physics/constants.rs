//! Physical constants, SI units.

/// Standard gravity used by the paper's reference values, m/s^2.
pub const G_MPS2: f64 = 9.81;
/// Sea-level air density (ISA), kg/m^3.
pub const RHO_SEA_LEVEL_KG_M3: f64 = 1.225;
/// Solar constant `I` of eq. 2, W/m^2.
pub const SOLAR_CONSTANT_W_M2: f64 = 1367.0;
/// Eccentricity of the earth's orbit `epsilon` of eq. 2.
pub const EARTH_ECCENTRICITY: f64 = 0.017;
/// Joules per watt-hour.
pub const J_PER_WH: f64 = 3600.0;
