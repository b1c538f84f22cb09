//! The quality condition set: a deterministic list of cycle problems over the conditions the
//! optimiser is used in, and the record of each one's best known cycle (with and without
//! dynamic soaring) against which the production path's plans are measured.
//!
//! # The set ([`conditions`])
//! - `day180`: the 24 whole solar hours of day 180 at 45 deg N in the paper's wind
//!   (`V_R = 8 m/s`, `p = 0.25`, `H_R = 20 m`, from the north), at the paper's settings, as
//!   `dynsoar day --day 180 --step 1h --h-min 1 --thrust-max-n 30 --v-min 7.7929 --tf-min 4
//!   --tf-max 40` poses them;
//! - `paper`: [`PAPER_CASES`] further conditions at the paper's settings;
//! - `companion`: [`COMPANION_CASES`] conditions at the companion's own settings (its `M`,
//!   control-smoothness weight and wingtip clearance `h_min + h_margin + plan_clearance`,
//!   [`CompanionSettings`]; the parameter file `params/companion/default.toml` gives them, read
//!   by `config::companion`).
//!
//! The `paper` and `companion` cases take the solar hour round-robin from [`HOURS`] (morning,
//! evening and night hours dense) and the day, latitude (both hemispheres), `V_R` 3-12 m/s,
//! `p` 0.1-0.4, `H_R` 10-40 m and the wind direction relative to the sun's azimuth from a
//! fixed hash of the case number: the same list on every machine.
//!
//! The paper's settings (Table 2 and the `day` flags): `M = 100`, 3 RK4 substeps, no
//! smoothing, `h_min = 1 m`, `T_max = 30 N`, `V_min = 7.7929 m/s`, `t_f` in 4-40 s.

use super::{problem_with_sun, CycleProblem, CycleSolution, OcpSettings};
use crate::physics::dynamics::{Aircraft, Control, State};
use crate::physics::sun::paper_sun;
use crate::physics::wind::{WindField, WindProfile};
use serde::{Deserialize, Serialize};

/// Number of `paper` cases besides the 24 of day 180.
pub const PAPER_CASES: usize = 60;
/// Number of `companion` cases.
pub const COMPANION_CASES: usize = 72;

/// Solar hours of the `paper` and `companion` cases, taken round-robin.
pub const HOURS: [f64; 24] = [
    0.0, 2.0, 4.0, 5.0, 5.5, 6.0, 6.5, 7.0, 7.5, 8.0, 9.0, 11.0, 13.0, 15.0, 16.0, 16.5, 17.0,
    17.5, 18.0, 18.5, 19.0, 20.0, 22.0, 23.5,
];
/// Days of the year.
pub const DAYS: [f64; 5] = [20.0, 80.0, 172.0, 266.0, 355.0];
/// Latitudes, deg (negative: southern hemisphere).
pub const LATITUDES_DEG: [f64; 8] = [-50.0, -35.0, -20.0, 0.0, 20.0, 35.0, 45.0, 60.0];
/// `V_R`, m/s.
pub const V_REF_MPS: [f64; 6] = [3.0, 4.5, 6.0, 8.0, 10.0, 12.0];
/// Power-law exponents `p`.
pub const EXPONENTS: [f64; 6] = [0.1, 0.16, 0.22, 0.28, 0.34, 0.4];
/// `H_R`, m.
pub const H_REF_M: [f64; 3] = [10.0, 20.0, 40.0];
/// Wind direction (FROM) relative to the sun's azimuth, deg.
pub const WIND_REL_SUN_DEG: [f64; 8] = [0.0, 45.0, 90.0, 135.0, 180.0, 225.0, 270.0, 315.0];

/// Which optimiser settings a case uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SettingsKind {
    /// The paper's problem (Table 2, `day` flags above).
    Paper,
    /// The companion's planner settings.
    Companion,
}

/// The companion's planner settings that shape its cycle problem.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct CompanionSettings {
    /// `M`.
    pub nodes: usize,
    /// Control-smoothness weight, W.
    pub control_rate_weight_w: f64,
    /// Wingtip clearance of eq. 36: `h_min + h_margin + plan_clearance`, m.
    pub h_clearance_m: f64,
}

/// One condition of the set.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Condition {
    /// Stable name, e.g. `day180-h06`, `paper-017`, `companion-033`.
    pub id: String,
    /// `day180`, `paper` or `companion`.
    pub group: String,
    /// Optimiser settings.
    pub settings: SettingsKind,
    /// Latitude, deg.
    pub lat_deg: f64,
    /// Day of the year `nd` (eq. 2).
    pub day: f64,
    /// Local solar time, h.
    pub solar_time_h: f64,
    /// `V_R`, m/s.
    pub v_ref_mps: f64,
    /// `p`.
    pub exponent: f64,
    /// `H_R`, m.
    pub h_ref_m: f64,
    /// Direction the wind blows FROM, deg clockwise from north.
    pub wind_from_deg: f64,
}

/// splitmix64: a fixed hash for the case axes.
fn mix(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9e37_79b9_7f4a_7c15);
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

fn pick<const N: usize>(axis: &[f64; N], case: u64, salt: u64) -> f64 {
    axis[(mix(case.wrapping_mul(0x1000_0001).wrapping_add(salt)) % N as u64) as usize]
}

fn sampled(group: &str, settings: SettingsKind, i: usize, base: u64) -> Condition {
    let c = base + i as u64;
    let lat = pick(&LATITUDES_DEG, c, 1);
    let day = pick(&DAYS, c, 2);
    let hour = HOURS[i % HOURS.len()];
    let rel = pick(&WIND_REL_SUN_DEG, c, 6);
    let az = paper_sun(lat, day, hour).azimuth_rad().to_degrees();
    Condition {
        id: format!("{group}-{i:03}"),
        group: group.to_string(),
        settings,
        lat_deg: lat,
        day,
        solar_time_h: hour,
        v_ref_mps: pick(&V_REF_MPS, c, 3),
        exponent: pick(&EXPONENTS, c, 4),
        h_ref_m: pick(&H_REF_M, c, 5),
        wind_from_deg: (az + rel).rem_euclid(360.0),
    }
}

/// The condition set (module docs): 24 + [`PAPER_CASES`] + [`COMPANION_CASES`] cases.
pub fn conditions() -> Vec<Condition> {
    let mut out: Vec<Condition> = (0..24)
        .map(|h| Condition {
            id: format!("day180-h{h:02}"),
            group: "day180".into(),
            settings: SettingsKind::Paper,
            lat_deg: 45.0,
            day: 180.0,
            solar_time_h: h as f64,
            v_ref_mps: 8.0,
            exponent: 0.25,
            h_ref_m: 20.0,
            wind_from_deg: 0.0,
        })
        .collect();
    out.extend((0..PAPER_CASES).map(|i| sampled("paper", SettingsKind::Paper, i, 1000)));
    out.extend(
        (0..COMPANION_CASES).map(|i| sampled("companion", SettingsKind::Companion, i, 2000)),
    );
    out
}

/// The paper's OCP settings for an aircraft (module docs).
pub fn paper_ocp(ac: &Aircraft) -> OcpSettings {
    let mut o = OcpSettings::for_aircraft(ac);
    o.nodes = 100;
    o.h_min_m = 1.0;
    o.thrust_max_n = 30.0;
    o.v_min_mps = 7.7929;
    o.tf_min_s = 4.0;
    o.tf_max_s = 40.0;
    o.control_rate_weight_w = 0.0;
    o
}

/// The companion's OCP settings (what its planner poses).
pub fn companion_ocp(ac: &Aircraft, c: &CompanionSettings) -> OcpSettings {
    let mut o = OcpSettings::for_aircraft(ac);
    o.nodes = c.nodes;
    o.h_min_m = c.h_clearance_m;
    o.control_rate_weight_w = c.control_rate_weight_w;
    o
}

impl Condition {
    /// The wind field of the condition (power law, default near-ground floor).
    pub fn wind(&self) -> WindField {
        let mut w = WindField::new(WindProfile::PowerLaw {
            v_ref_mps: self.v_ref_mps,
            h_ref_m: self.h_ref_m,
            exponent: self.exponent,
        });
        w.from_rad = self.wind_from_deg.to_radians();
        w
    }

    /// The DS cycle problem of the condition (the paper's sun, eqs. 2-3, unattenuated;
    /// sea-level air). Its no-DS twin is [`CycleProblem::without_wind`].
    pub fn problem(&self, ac: &Aircraft, comp: &CompanionSettings) -> CycleProblem {
        let ocp = match self.settings {
            SettingsKind::Paper => paper_ocp(ac),
            SettingsKind::Companion => companion_ocp(ac, comp),
        };
        let sun = paper_sun(self.lat_deg, self.day, self.solar_time_h);
        problem_with_sun(*ac, self.wind(), &sun, 1.0, ocp)
    }
}

/// A stored cycle: enough to warm-start from it and to re-check it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CycleRecord {
    /// Average net power `E_sp / t_f`, W.
    pub avg_net_power_w: f64,
    /// The same from an accurate re-integration of the controls, W.
    pub reintegrated_w: f64,
    /// Largest scaled interval defect of that re-integration.
    pub max_defect: f64,
    /// `t_f`, s.
    pub tf_s: f64,
    /// Turn sign.
    pub turn_sign: f64,
    /// Which start or continuation found it.
    pub found_by: String,
    /// `M + 1` node states `[V, psi, gamma, h, x, y]` (wind-aligned paper frame).
    pub states: Vec<[f64; 6]>,
    /// `M` interval controls `[mu, C_L, T]`.
    pub controls: Vec<[f64; 3]>,
}

fn round(v: f64, digits: i32) -> f64 {
    let s = 10f64.powi(digits);
    (v * s).round() / s
}

impl CycleRecord {
    /// From a solution (states and controls rounded to 1e-6).
    pub fn from_solution(sol: &CycleSolution, found_by: &str, reint_w: f64, defect: f64) -> Self {
        CycleRecord {
            avg_net_power_w: sol.avg_net_power_w,
            reintegrated_w: reint_w,
            max_defect: defect,
            tf_s: sol.tf_s,
            turn_sign: sol.turn_sign,
            found_by: found_by.to_string(),
            states: sol
                .states
                .iter()
                .map(|x| x.to_array().map(|v| round(v, 6)))
                .collect(),
            controls: sol
                .controls
                .iter()
                .map(|u| u.to_array().map(|v| round(v, 6)))
                .collect(),
        }
    }

    /// As a (not re-solved) solution, for a warm start or a re-check (`None` when the lengths
    /// are inconsistent or a value is not finite).
    pub fn to_solution(&self) -> Option<CycleSolution> {
        let m = self.controls.len();
        if m < 2 || self.states.len() != m + 1 || (self.tf_s.is_nan() || self.tf_s <= 0.0) {
            return None;
        }
        let finite = self.states.iter().flatten().all(|v| v.is_finite())
            && self.controls.iter().flatten().all(|v| v.is_finite());
        if !finite {
            return None;
        }
        Some(CycleSolution {
            status: super::SolveStatus::Converged,
            converged: true,
            tf_s: self.tf_s,
            t_s: (0..=m).map(|k| self.tf_s * k as f64 / m as f64).collect(),
            states: self.states.iter().map(|x| State::from_array(*x)).collect(),
            controls: self
                .controls
                .iter()
                .map(|u| Control {
                    mu_rad: u[0],
                    cl: u[1],
                    thrust_n: u[2],
                })
                .collect(),
            energy: Default::default(),
            energy_closure_j: 0.0,
            avg_net_power_w: self.avg_net_power_w,
            p_thrust_max_w: 0.0,
            min_clearance_m: 0.0,
            h_min_m: 0.0,
            iterations: 0,
            solve_ms: 0.0,
            qp_ms: 0.0,
            qps: 0,
            qp_iterations: 0,
            kkt_residual: 0.0,
            feas_residual: 0.0,
            turn_sign: if self.turn_sign < 0.0 { -1.0 } else { 1.0 },
            substeps: 0,
            starts: Vec::new(),
            multipliers: Default::default(),
        })
    }
}

/// The best known cycles of one condition.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BestKnownCase {
    /// The condition.
    pub condition: Condition,
    /// `M` of the case's problem.
    pub nodes: usize,
    /// Eq. 36 clearance of the case's problem, m.
    pub h_min_m: f64,
    /// Control-smoothness weight, W.
    pub control_rate_weight_w: f64,
    /// Best known DS cycle (None: none found).
    pub ds: Option<CycleRecord>,
    /// Best known no-DS cycle (`CycleProblem::without_wind`).
    pub no_ds: Option<CycleRecord>,
}

/// The committed data file (`tests/data/quality/best_known.json`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BestKnownFile {
    /// `dynsoar-best-known`.
    pub format: String,
    /// Schema version ([`BEST_KNOWN_VERSION`]).
    pub version: u32,
    /// The command that regenerates the file.
    pub command: String,
    /// Aircraft file name.
    pub aircraft: String,
    /// The companion settings the `companion` cases used.
    pub companion: CompanionSettings,
    /// A description of the search that produced it.
    pub search: String,
    /// One entry per condition, in [`conditions`] order.
    pub cases: Vec<BestKnownCase>,
}

/// Schema version of [`BestKnownFile`].
pub const BEST_KNOWN_VERSION: u32 = 1;
/// The format tag of [`BestKnownFile`].
pub const BEST_KNOWN_FORMAT: &str = "dynsoar-best-known";

/// Whether a production value is within the quality tolerance of the best known:
/// `value >= best - max(1 % |best|, 0.5 W)`.
pub fn within_tolerance(value_w: f64, best_w: f64) -> bool {
    value_w.is_finite() && value_w >= best_w - (0.01 * best_w.abs()).max(0.5)
}

/// Features of a problem for neighbour search: the sun in the wind frame (direction times
/// `I_1`), `V_R`, `p`, `log2 H_R`, scaled so that one step of an axis is about one unit.
pub fn features(c: &Condition, p: &CycleProblem) -> [f64; 8] {
    let i1 = p.i1_w / 40.0;
    let hours = 2.0 * std::f64::consts::PI * c.solar_time_h / 24.0;
    [
        p.sun_dir[0] * i1,
        p.sun_dir[1] * i1,
        p.sun_dir[2].max(0.0) * i1 * 2.0,
        c.v_ref_mps / 2.0,
        c.exponent / 0.06,
        c.h_ref_m.log2(),
        hours.cos(),
        hours.sin(),
    ]
}

/// For each problem, the indices of its `k` nearest others of the same settings (by
/// [`features`]); the `day180` cases also have their neighbouring hours (cyclic, +-1, +-2).
pub fn neighbours(cases: &[Condition], problems: &[CycleProblem], k: usize) -> Vec<Vec<usize>> {
    let f: Vec<[f64; 8]> = cases
        .iter()
        .zip(problems)
        .map(|(c, p)| features(c, p))
        .collect();
    (0..cases.len())
        .map(|i| {
            let mut d: Vec<(f64, usize)> = (0..cases.len())
                .filter(|&j| j != i && cases[j].settings == cases[i].settings)
                .map(|j| {
                    let s: f64 = f[i].iter().zip(&f[j]).map(|(a, b)| (a - b).powi(2)).sum();
                    (s, j)
                })
                .collect();
            d.sort_by(|a, b| a.0.total_cmp(&b.0));
            let mut nb: Vec<usize> = d.iter().take(k).map(|x| x.1).collect();
            if cases[i].group == "day180" {
                for dh in [-2.0, -1.0, 1.0, 2.0] {
                    let h = (cases[i].solar_time_h + dh).rem_euclid(24.0);
                    if let Some(j) = cases
                        .iter()
                        .position(|c| c.group == "day180" && c.solar_time_h == h)
                    {
                        if !nb.contains(&j) {
                            nb.push(j);
                        }
                    }
                }
            }
            nb
        })
        .collect()
}

/// For each problem, the `k` nearest images of the other problems under the cycle problem's
/// symmetries ([`super::symmetry`]: the mirror across the wind axis and, in calm air, a turn
/// about the vertical), by the atlas key ([`super::atlas::Key`]); `same(i, j)` says whether
/// problems `i` and `j` share the settings a mapped cycle needs (aircraft, `M`, clearance).
/// The identity is left out: [`neighbours`] covers it. On day 180, for one, the morning hour
/// `12 - k` and the evening hour `12 + k` are each other's mirror image exactly (distance 0).
pub fn symmetric_neighbours(
    problems: &[CycleProblem],
    same: &dyn Fn(usize, usize) -> bool,
    k: usize,
) -> Vec<Vec<(usize, super::symmetry::Symmetry)>> {
    use super::atlas::Key;
    let keys: Vec<Key> = problems.iter().map(Key::of).collect();
    (0..problems.len())
        .map(|i| {
            let mut d: Vec<(f64, usize, super::symmetry::Symmetry)> = (0..problems.len())
                .filter(|&j| j != i && same(i, j))
                .filter_map(|j| {
                    keys[j]
                        .symmetries_to(&keys[i])
                        .into_iter()
                        .filter(|s| !s.is_identity())
                        .map(|s| (keys[i].distance(&keys[j].mapped(&s)), j, s))
                        .filter(|x| x.0.is_finite())
                        .min_by(|a, b| a.0.total_cmp(&b.0))
                })
                .collect();
            d.sort_by(|a, b| a.0.total_cmp(&b.0));
            d.into_iter().take(k).map(|(_, j, s)| (j, s)).collect()
        })
        .collect()
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used)]
    use super::*;

    #[test]
    fn morning_and_evening_hours_of_day_180_are_mirror_images() {
        let ac = Aircraft::paper();
        let comp = CompanionSettings {
            nodes: 40,
            control_rate_weight_w: 10.0,
            h_clearance_m: 2.5,
        };
        let cases: Vec<Condition> = conditions()
            .into_iter()
            .filter(|c| c.group == "day180")
            .collect();
        let at = |h: f64| cases.iter().position(|c| c.solar_time_h == h).unwrap();
        for calm in [false, true] {
            let problems: Vec<CycleProblem> = cases
                .iter()
                .map(|c| {
                    let p = c.problem(&ac, &comp);
                    if calm {
                        p.without_wind()
                    } else {
                        p
                    }
                })
                .collect();
            let nb = symmetric_neighbours(&problems, &|_, _| true, 2);
            let (h07, h17) = (at(7.0), at(17.0));
            let first = nb[h07][0];
            assert_eq!(first.0, h17, "calm {calm}: {:?}", nb[h07]);
            assert!(!first.1.is_identity());
            // The mapped problem key is the other's exactly.
            let k = crate::optim::atlas::Key::of(&problems[h17]).mapped(&first.1);
            assert!(k.distance(&crate::optim::atlas::Key::of(&problems[h07])) < 1e-6);
            // A different clearance is not the same settings.
            let none = symmetric_neighbours(&problems, &|i, j| i == j, 2);
            assert!(none.iter().all(Vec::is_empty));
        }
    }

    #[test]
    fn the_set_covers_the_axes_and_is_deterministic() {
        let a = conditions();
        assert_eq!(a, conditions());
        assert!(a.len() >= 150);
        let mut ids: Vec<&str> = a.iter().map(|c| c.id.as_str()).collect();
        ids.sort();
        ids.dedup();
        assert_eq!(ids.len(), a.len());
        let count = |f: &dyn Fn(&Condition) -> bool| a.iter().filter(|c| f(c)).count();
        assert!(count(&|c| c.lat_deg < 0.0) >= 20);
        assert!(count(&|c| c.settings == SettingsKind::Companion) >= 50);
        assert!(count(&|c| c.solar_time_h < 9.5 && c.solar_time_h >= 4.0) >= 30);
        assert!(count(&|c| c.solar_time_h >= 15.0 && c.solar_time_h <= 20.0) >= 30);
        for v in V_REF_MPS {
            assert!(count(&|c| c.v_ref_mps == v) >= 8, "V_R {v}");
        }
        for p in EXPONENTS {
            assert!(count(&|c| c.exponent == p) >= 8, "p {p}");
        }
        for h in H_REF_M {
            assert!(count(&|c| c.h_ref_m == h) >= 15, "H_R {h}");
        }
    }
}
