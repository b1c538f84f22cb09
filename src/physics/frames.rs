//! Rotations between the frames of [`crate::physics`]: ENU, NED and the wind-aligned paper frame.

/// A unit vector or vector in the wind-aligned paper frame: `x` downwind, `y` left of
/// downwind, `h` up (eq. 7's frame).
pub type WindFrameVec = [f64; 3];

/// Unit vectors (in ENU, horizontal) of the wind-aligned frame's `x` (downwind) and `y`
/// (left of downwind) axes, for a wind blowing FROM `wind_from_rad` (clockwise from true north,
/// the MAVLink WIND convention).
pub fn wind_axes_enu(wind_from_rad: f64) -> ([f64; 2], [f64; 2]) {
    let (s, c) = wind_from_rad.sin_cos();
    // Downwind points to the bearing from + pi: (east, north) = (-sin, -cos).
    let x_axis = [-s, -c];
    // Left of downwind: downwind rotated +90 deg counter-clockwise seen from above.
    let y_axis = [c, -s];
    (x_axis, y_axis)
}

/// ENU vector -> wind-aligned paper frame (`x` downwind, `y` left, `h` up).
pub fn enu_to_wind(v_enu: [f64; 3], wind_from_rad: f64) -> WindFrameVec {
    let (xa, ya) = wind_axes_enu(wind_from_rad);
    [
        v_enu[0] * xa[0] + v_enu[1] * xa[1],
        v_enu[0] * ya[0] + v_enu[1] * ya[1],
        v_enu[2],
    ]
}

/// Wind-aligned paper frame -> ENU.
pub fn wind_to_enu(v_wind: WindFrameVec, wind_from_rad: f64) -> [f64; 3] {
    let (xa, ya) = wind_axes_enu(wind_from_rad);
    [
        v_wind[0] * xa[0] + v_wind[1] * ya[0],
        v_wind[0] * xa[1] + v_wind[1] * ya[1],
        v_wind[2],
    ]
}

/// ENU -> NED.
pub fn enu_to_ned(v: [f64; 3]) -> [f64; 3] {
    [v[1], v[0], -v[2]]
}

/// NED -> ENU.
pub fn ned_to_enu(v: [f64; 3]) -> [f64; 3] {
    [v[1], v[0], -v[2]]
}

/// Heading `psi` of the paper frame (from `+y` toward `+x`) -> true course over the air,
/// clockwise from north, rad, for a wind from `wind_from_rad`.
pub fn paper_heading_to_true_rad(psi_rad: f64, wind_from_rad: f64) -> f64 {
    // Horizontal air-relative direction in the wind frame: (sin psi, cos psi).
    let enu = wind_to_enu([psi_rad.sin(), psi_rad.cos(), 0.0], wind_from_rad);
    wrap_2pi(enu[0].atan2(enu[1]))
}

/// True heading (clockwise from north, rad) -> paper-frame heading `psi`.
pub fn true_heading_to_paper_rad(heading_rad: f64, wind_from_rad: f64) -> f64 {
    let w = enu_to_wind([heading_rad.sin(), heading_rad.cos(), 0.0], wind_from_rad);
    w[0].atan2(w[1])
}

/// Wrap an angle to `[0, 2 pi)`.
pub fn wrap_2pi(a: f64) -> f64 {
    let t = a.rem_euclid(std::f64::consts::TAU);
    if t.is_finite() {
        t
    } else {
        0.0
    }
}

/// Wrap an angle to `(-pi, pi]`.
pub fn wrap_pi(a: f64) -> f64 {
    let t = wrap_2pi(a);
    if t > std::f64::consts::PI {
        t - std::f64::consts::TAU
    } else {
        t
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    #[test]
    fn paper_case_wind_from_north_gives_x_south_y_east() {
        let (xa, ya) = wind_axes_enu(0.0);
        assert!((xa[0] - 0.0).abs() < 1e-12 && (xa[1] + 1.0).abs() < 1e-12);
        assert!((ya[0] - 1.0).abs() < 1e-12 && ya[1].abs() < 1e-12);
    }

    #[test]
    fn round_trip_and_heading() {
        for k in 0..12 {
            let from = k as f64 * 0.5;
            let v = [0.3, -0.7, 0.2];
            let back = wind_to_enu(enu_to_wind(v, from), from);
            for i in 0..3 {
                assert!((back[i] - v[i]).abs() < 1e-12);
            }
            let psi = 0.4 * k as f64 - 2.0;
            let t = paper_heading_to_true_rad(psi, from);
            assert!((wrap_pi(true_heading_to_paper_rad(t, from) - psi)).abs() < 1e-12);
        }
        // Wind from north, psi = 90 deg flies along +x = downwind = south (180 deg true).
        let t = paper_heading_to_true_rad(std::f64::consts::FRAC_PI_2, 0.0);
        assert!((t - std::f64::consts::PI).abs() < 1e-12);
    }
}
