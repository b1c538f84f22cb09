//! Attitude maps of section 3.3: the power a small solar UAV can take from the wind gradient
//! (eq. 20) and from the sun with the best bank angle (eq. 25), and their sum (eq. 28), over
//! heading `psi` and flight-path angle `gamma`, in the wind-aligned paper frame.
//!
//! $$ P_{wind} = -\frac{dV_W}{dh} m V^2 \sin\gamma\cos\gamma\sin\psi \quad (20) $$
//! $$ P_{sun} = I_1 \sqrt{A^2 + B^2} \quad (25) $$
//! $$ P_{in} = P_{wind} + P_{sun} \quad (28) $$
//!
//! Maxima: eq. 21 `max P_wind = dV_W/dh m V^2 / 2` at `(psi, gamma) = (-90, 45) deg` and
//! `(90, -45) deg`; eq. 27 `max P_sun = I_1` wherever the wing normal can point at the sun.
//!
//! Note on eq. 26: with the wing normal of eq. 23, `max_gamma B` is reached at
//! `sin gamma = -(sin psi n_s1 + cos psi n_s2) / sqrt((sin psi n_s1 + cos psi n_s2)^2 + n_s3^2)`
//! (nose down toward a sun ahead); eq. 26 as printed has the opposite sign.
//! [`eq26_gamma_rad`] uses the sign that follows from eq. 23.

use crate::physics::solar::best_bank_factor;
use serde::Serialize;

/// Inputs of one attitude map.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct AttitudeInputs {
    /// Aircraft mass `m`, kg.
    pub mass_kg: f64,
    /// Airspeed `V`, m/s.
    pub v_mps: f64,
    /// Wind gradient `dV_W/dh`, 1/s.
    pub shear_per_s: f64,
    /// Unit sun vector in the wind-aligned paper frame.
    pub sun_dir: [f64; 3],
    /// Eq. 22's `I_1`, W (0 at night).
    pub i1_w: f64,
}

/// Which power a map shows.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum MapKind {
    /// Eq. 20 only.
    Wind,
    /// Eq. 25 only.
    Solar,
    /// Eq. 28 (wind + solar).
    Total,
}

impl MapKind {
    /// All three kinds.
    pub const ALL: [MapKind; 3] = [MapKind::Wind, MapKind::Solar, MapKind::Total];

    /// Lower-case name.
    pub fn name(&self) -> &'static str {
        match self {
            MapKind::Wind => "wind",
            MapKind::Solar => "solar",
            MapKind::Total => "total",
        }
    }
}

/// Eq. 20: wind power at heading `psi`, flight-path angle `gamma`, W.
pub fn wind_power_w(inp: &AttitudeInputs, psi_rad: f64, gamma_rad: f64) -> f64 {
    -inp.shear_per_s
        * inp.mass_kg
        * inp.v_mps
        * inp.v_mps
        * gamma_rad.sin()
        * gamma_rad.cos()
        * psi_rad.sin()
}

/// Eq. 25 times `I_1`: solar power with the best bank, W (0 with the sun below the horizon).
pub fn solar_power_best_bank_w(inp: &AttitudeInputs, psi_rad: f64, gamma_rad: f64) -> f64 {
    if inp.i1_w <= 0.0 || inp.sun_dir[2] <= 0.0 {
        return 0.0;
    }
    inp.i1_w * best_bank_factor(inp.sun_dir, psi_rad, gamma_rad).0
}

/// Power of `kind` at `(psi, gamma)`, W.
pub fn power_w(inp: &AttitudeInputs, kind: MapKind, psi_rad: f64, gamma_rad: f64) -> f64 {
    match kind {
        MapKind::Wind => wind_power_w(inp, psi_rad, gamma_rad),
        MapKind::Solar => solar_power_best_bank_w(inp, psi_rad, gamma_rad),
        MapKind::Total => {
            wind_power_w(inp, psi_rad, gamma_rad) + solar_power_best_bank_w(inp, psi_rad, gamma_rad)
        }
    }
}

/// Eq. 21: the largest wind power, W.
pub fn eq21_max_wind_w(inp: &AttitudeInputs) -> f64 {
    0.5 * inp.shear_per_s.abs() * inp.mass_kg * inp.v_mps * inp.v_mps
}

/// The flight-path angle (rad) that points the best-banked wing normal at the sun for heading
/// `psi` (eq. 26 with the sign that follows from eq. 23; see the module note).
pub fn eq26_gamma_rad(sun_dir: [f64; 3], psi_rad: f64) -> f64 {
    let u = psi_rad.sin() * sun_dir[0] + psi_rad.cos() * sun_dir[1];
    (-u).atan2(sun_dir[2])
}

/// A map's grid and values.
#[derive(Debug, Clone, Serialize)]
pub struct AttitudeMap {
    /// Which power.
    pub kind: MapKind,
    /// Headings of the columns, deg.
    pub psi_deg: Vec<f64>,
    /// Flight-path angles of the rows, deg.
    pub gamma_deg: Vec<f64>,
    /// `values_w[i_gamma][i_psi]`, W.
    pub values_w: Vec<Vec<f64>>,
    /// The maximum over the grid.
    pub max: MapMax,
}

/// Where a map peaks.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct MapMax {
    /// Largest value, W.
    pub value_w: f64,
    /// Heading there, deg.
    pub psi_deg: f64,
    /// Flight-path angle there, deg.
    pub gamma_deg: f64,
}

/// A rectangular `(psi, gamma)` domain in degrees with a step.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Domain {
    /// Heading range, deg.
    pub psi_deg: (f64, f64),
    /// Flight-path-angle range, deg.
    pub gamma_deg: (f64, f64),
    /// Grid step, deg (> 0).
    pub step_deg: f64,
}

impl Domain {
    /// The full map of Figs. 6-8: `psi` in `[-180, 180]`, `gamma` in `[-90, 90]`.
    pub fn full(step_deg: f64) -> Self {
        Domain {
            psi_deg: (-180.0, 180.0),
            gamma_deg: (-90.0, 90.0),
            step_deg,
        }
    }

    /// The half used for Figs. 9-10 and 12 (the map is symmetric about the origin):
    /// `-180 < psi <= 0`, `0 < gamma < 90`.
    pub fn upwind_climb(step_deg: f64) -> Self {
        Domain {
            psi_deg: (-180.0, 0.0),
            gamma_deg: (0.0, 90.0),
            step_deg,
        }
    }

    fn axis(lo: f64, hi: f64, step: f64) -> Vec<f64> {
        let step = if step.is_finite() && step > 1e-6 {
            step
        } else {
            1.0
        };
        let n = (((hi - lo) / step).round().max(1.0)) as usize;
        (0..=n)
            .map(|i| lo + (hi - lo) * i as f64 / n as f64)
            .collect()
    }

    /// Heading axis, deg.
    pub fn psi_axis(&self) -> Vec<f64> {
        Self::axis(self.psi_deg.0, self.psi_deg.1, self.step_deg)
    }

    /// Flight-path-angle axis, deg.
    pub fn gamma_axis(&self) -> Vec<f64> {
        Self::axis(self.gamma_deg.0, self.gamma_deg.1, self.step_deg)
    }
}

/// Compute a map over `domain`.
pub fn map(inp: &AttitudeInputs, kind: MapKind, domain: &Domain) -> AttitudeMap {
    let psi_deg = domain.psi_axis();
    let gamma_deg = domain.gamma_axis();
    let mut max = MapMax {
        value_w: f64::NEG_INFINITY,
        psi_deg: 0.0,
        gamma_deg: 0.0,
    };
    let values_w: Vec<Vec<f64>> = gamma_deg
        .iter()
        .map(|&g| {
            psi_deg
                .iter()
                .map(|&p| {
                    let v = power_w(inp, kind, p.to_radians(), g.to_radians());
                    if v > max.value_w {
                        max = MapMax {
                            value_w: v,
                            psi_deg: p,
                            gamma_deg: g,
                        };
                    }
                    v
                })
                .collect()
        })
        .collect();
    AttitudeMap {
        kind,
        psi_deg,
        gamma_deg,
        values_w,
        max,
    }
}

/// The maximum of `kind` over `domain`: a grid search at `domain.step_deg`, then a
/// compass search refined down to 1e-4 deg from the best grid point (stays inside the domain).
pub fn maximum(inp: &AttitudeInputs, kind: MapKind, domain: &Domain) -> MapMax {
    let grid = map(inp, kind, domain).max;
    let f = |p: f64, g: f64| power_w(inp, kind, p.to_radians(), g.to_radians());
    let (mut p, mut g, mut best) = (grid.psi_deg, grid.gamma_deg, grid.value_w);
    let mut step = domain.step_deg.max(1e-3);
    let clamp_p = |x: f64| x.clamp(domain.psi_deg.0, domain.psi_deg.1);
    let clamp_g = |x: f64| x.clamp(domain.gamma_deg.0, domain.gamma_deg.1);
    while step > 1e-4 {
        let mut moved = false;
        for (dp, dg) in [(1.0, 0.0), (-1.0, 0.0), (0.0, 1.0), (0.0, -1.0)] {
            let (pn, gn) = (clamp_p(p + dp * step), clamp_g(g + dg * step));
            let v = f(pn, gn);
            if v > best {
                (p, g, best) = (pn, gn, v);
                moved = true;
            }
        }
        if !moved {
            step *= 0.5;
        }
    }
    MapMax {
        value_w: best,
        psi_deg: p,
        gamma_deg: g,
    }
}

/// The wind-only optimum of eq. 20 in the upwind-climb half: `(psi, gamma) = (-90, 45) deg`.
pub const WIND_OPTIMUM_DEG: (f64, f64) = (-90.0, 45.0);

/// Angular distance (deg, in the `(psi, gamma)` plane) of a maximum from [`WIND_OPTIMUM_DEG`].
pub fn distance_to_wind_optimum_deg(m: &MapMax) -> f64 {
    (m.psi_deg - WIND_OPTIMUM_DEG.0).hypot(m.gamma_deg - WIND_OPTIMUM_DEG.1)
}

/// One point of a sweep of the maximum (Figs. 9, 10, 12).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct SweepPoint {
    /// The swept value (speed m/s, shear 1/s, or solar time h).
    pub value: f64,
    /// Maximum of the total map in the upwind-climb half.
    pub max: MapMax,
    /// Maximum of the wind-only part there, W (eq. 21).
    pub wind_max_w: f64,
    /// Solar part at the total maximum, W.
    pub solar_at_max_w: f64,
    /// Grid points within 0.5 W of the maximum (the paper's near-maximum band).
    pub near_max_points: usize,
    /// Distance of the maximum from `(-90, 45) deg`, deg.
    pub distance_to_wind_optimum_deg: f64,
}

/// Maximum of the total map for each input set (one per swept value).
pub fn sweep(points: &[(f64, AttitudeInputs)], domain: &Domain) -> Vec<SweepPoint> {
    points
        .iter()
        .map(|(value, inp)| {
            let m = maximum(inp, MapKind::Total, domain);
            let grid = map(inp, MapKind::Total, domain);
            let near = grid
                .values_w
                .iter()
                .flatten()
                .filter(|&&v| (m.value_w - v).abs() <= 0.5)
                .count();
            SweepPoint {
                value: *value,
                max: m,
                wind_max_w: eq21_max_wind_w(inp),
                solar_at_max_w: solar_power_best_bank_w(
                    inp,
                    m.psi_deg.to_radians(),
                    m.gamma_deg.to_radians(),
                ),
                near_max_points: near,
                distance_to_wind_optimum_deg: distance_to_wind_optimum_deg(&m),
            }
        })
        .collect()
}
