//! The cycle atlas: best-known cycles over the condition space, stored as warm starts.
//!
//! An atlas holds, for one aircraft and one node count `M`, cycles found by a slow search
//! (`dynsoar atlas build`: [`super::search::search_cycle`], then continuation between
//! neighbouring conditions) at a grid of conditions. A solve looks up the entries nearest to
//! its own conditions ([`Atlas::nearest`]) and starts from them ([`super::starts::Seed`]); nothing
//! from an atlas is used without a converged re-solve of the actual problem.
//!
//! # Conditions (the lookup key, [`Key`])
//! What selects the cycle, in the wind-aligned frame:
//! - the sun as the vector `(I_1 / 100 W) s` (eq. 22 `I_1` times the unit sun vector of the
//!   wind frame): zero at night, so every night entry is one point whatever the sun's azimuth;
//! - the wind as its speed at 20 m and its local exponent `h V_w'(h) / V_w(h)` at 10 m
//!   (for a power law `V_R (h / H_R)^p` these are `V_R (20 / H_R)^p` and `p`, so `H_R` needs
//!   no axis of its own; a log law maps to its own pair);
//! - the clearance `h_min`.
//!
//! The distance is Euclidean in these features divided by [`FEATURE_SCALE`]. An entry also
//! serves the conditions it maps to under the problem's symmetries
//! ([`super::symmetry`]): its mirror image across the wind axis, and in calm air every
//! azimuth of the sun.
//!
//! # File (JSON)
//! `format`, the aircraft [`fingerprint`], `nodes` (`M`), the settings of the search
//! (informative) and the entries (states and controls as `f32`). A file that does not parse,
//! has another format, another aircraft's fingerprint or another `M` is refused by
//! [`Atlas::load`] with an error naming the file; callers then solve without it.

use super::starts::Seed;
use super::symmetry::Symmetry;
use super::{CycleProblem, CycleSolution, Multipliers, SolveStatus};
use crate::physics::dynamics::{Aircraft, Control, State};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// Wind speed at 20 m below which a condition is calm, m/s.
pub const CALM_V20_MPS: f64 = 0.05;

/// Largest scaled distance ([`Key::distance`]) at which an entry is used as a start.
pub const MAX_SEED_DISTANCE: f64 = 8.0;

/// Format version of the atlas file.
pub const FORMAT: u32 = 1;

/// Scales of the key's features: sun vector (3, per 100 W of `I_1`), wind at 20 m (m/s),
/// local exponent, clearance (m).
pub const FEATURE_SCALE: [f64; 6] = [0.15, 0.15, 0.15, 1.0, 0.06, 1.5];

/// The conditions of a cycle problem, as the atlas compares them.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Key {
    /// `I_1 s / 100 W`, wind-aligned frame.
    pub sun: [f64; 3],
    /// Wind speed at 20 m, m/s.
    pub v20_mps: f64,
    /// Local exponent `h V_w' / V_w` at 10 m.
    pub exponent: f64,
    /// Clearance `h_min`, m.
    pub h_min_m: f64,
}

impl Key {
    /// The key of a problem.
    pub fn of(problem: &CycleProblem) -> Key {
        let f = problem.i1_w / 100.0;
        let d = problem.sun_dir;
        let w = &problem.model.wind;
        let v20 = w.speed_mps(20.0);
        let (v10, g10) = w.speed_and_gradient(10.0f64);
        let exponent = if v10 > 1e-6 { 10.0 * g10 / v10 } else { 0.0 };
        Key {
            sun: [f * d[0], f * d[1], f * d[2]],
            v20_mps: v20,
            exponent,
            h_min_m: problem.ocp.h_min_m,
        }
    }

    fn features(&self) -> [f64; 6] {
        [
            self.sun[0],
            self.sun[1],
            self.sun[2],
            self.v20_mps,
            self.exponent,
            self.h_min_m,
        ]
    }

    /// Scaled distance to another key.
    pub fn distance(&self, other: &Key) -> f64 {
        let (a, b) = (self.features(), other.features());
        (0..6)
            .map(|i| ((a[i] - b[i]) / FEATURE_SCALE[i]).powi(2))
            .sum::<f64>()
            .sqrt()
    }

    /// The features divided by their scales ([`FEATURE_SCALE`]).
    fn scaled(&self) -> [f64; 6] {
        let f = self.features();
        std::array::from_fn(|i| f[i] / FEATURE_SCALE[i])
    }

    fn is_finite(&self) -> bool {
        self.features().iter().all(|v| v.is_finite())
    }

    /// Whether the air is calm (no wind axis: the sun's azimuth is free).
    pub fn is_calm(&self) -> bool {
        self.v20_mps < CALM_V20_MPS
    }

    /// This key under a symmetry (the sun vector mapped).
    pub fn mapped(&self, s: &Symmetry) -> Key {
        Key {
            sun: s.vector(self.sun),
            ..*self
        }
    }

    /// The symmetries that may carry a cycle of these conditions toward `target`'s: the
    /// identity and the mirror; when both are calm, each turned so that the sun's azimuth
    /// is `target`'s.
    pub fn symmetries_to(&self, target: &Key) -> Vec<Symmetry> {
        let mut out = vec![
            Symmetry::IDENTITY,
            Symmetry {
                mirror: true,
                turn_rad: 0.0,
            },
        ];
        let horizontal = |v: &[f64; 3]| v[0].hypot(v[1]);
        if self.is_calm()
            && target.is_calm()
            && horizontal(&self.sun) > 1e-6
            && horizontal(&target.sun) > 1e-6
        {
            let az = |v: [f64; 3]| v[0].atan2(v[1]);
            let want = az(target.sun);
            for mirror in [false, true] {
                let m = Symmetry {
                    mirror,
                    turn_rad: 0.0,
                };
                let have = az(m.vector(self.sun));
                let d = want - have;
                let turn = d - std::f64::consts::TAU * (d / std::f64::consts::TAU).round();
                if turn.abs() > 1e-9 {
                    out.push(Symmetry {
                        mirror,
                        turn_rad: turn,
                    });
                }
            }
        }
        out
    }
}

/// One stored cycle.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Entry {
    /// Conditions.
    pub key: Key,
    /// `E_sp / t_f` the search found, W.
    pub avg_net_power_w: f64,
    /// `t_f`, s.
    pub tf_s: f64,
    /// Turn sign.
    pub turn_sign: f64,
    /// Node states `[V, psi, gamma, h, x, y]`.
    pub states: Vec<[f32; 6]>,
    /// Interval controls `[mu, C_L, T]`.
    pub controls: Vec<[f32; 3]>,
}

impl Entry {
    /// From a solution.
    pub fn from_solution(key: Key, s: &CycleSolution) -> Entry {
        Entry {
            key,
            avg_net_power_w: s.avg_net_power_w,
            tf_s: s.tf_s,
            turn_sign: s.turn_sign,
            states: s
                .states
                .iter()
                .map(|x| x.to_array().map(|v| v as f32))
                .collect(),
            controls: s
                .controls
                .iter()
                .map(|u| u.to_array().map(|v| v as f32))
                .collect(),
        }
    }

    /// As a warm-start cycle (no multipliers).
    pub fn cycle(&self) -> CycleSolution {
        let m = self.controls.len();
        let states: Vec<State<f64>> = self
            .states
            .iter()
            .map(|x| State::from_array(x.map(f64::from)))
            .collect();
        let controls: Vec<Control<f64>> = self
            .controls
            .iter()
            .map(|u| {
                let u = u.map(f64::from);
                Control {
                    mu_rad: u[0],
                    cl: u[1],
                    thrust_n: u[2],
                }
            })
            .collect();
        CycleSolution {
            status: SolveStatus::Converged,
            converged: true,
            tf_s: self.tf_s,
            t_s: (0..=m).map(|k| self.tf_s * k as f64 / m as f64).collect(),
            states,
            controls,
            energy: Default::default(),
            energy_closure_j: 0.0,
            avg_net_power_w: self.avg_net_power_w,
            p_thrust_max_w: 0.0,
            min_clearance_m: 0.0,
            h_min_m: self.key.h_min_m,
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
            multipliers: Multipliers::default(),
        }
    }

    fn is_consistent(&self, nodes: usize) -> bool {
        self.controls.len() == nodes
            && self.states.len() == nodes + 1
            && self.tf_s.is_finite()
            && self.tf_s > 0.0
            && self.avg_net_power_w.is_finite()
            && self.key.is_finite()
            && self.states.iter().flatten().all(|v| v.is_finite())
            && self.controls.iter().flatten().all(|v| v.is_finite())
    }
}

/// What the search that built an atlas used (informative: a lookup only compares the
/// aircraft and `M`).
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
pub struct BuildInfo {
    /// Name of the settings (`paper`, `companion`).
    pub settings: String,
    /// Control-smoothness weight, W.
    pub control_rate_weight_w: f64,
    /// `t_f` bounds, s.
    pub tf_bounds_s: [f64; 2],
    /// Command that rebuilds the file.
    pub command: String,
}

/// An atlas file.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Atlas {
    /// [`FORMAT`].
    pub format: u32,
    /// [`fingerprint`] of the aircraft.
    pub aircraft: String,
    /// Node count `M` of every entry.
    pub nodes: usize,
    /// How it was built.
    pub build: BuildInfo,
    /// The cycles.
    pub entries: Vec<Entry>,
}

/// Why an atlas was refused.
#[derive(Debug, thiserror::Error)]
pub enum AtlasError {
    /// Unreadable or not an atlas.
    #[error("atlas {path}: {why}")]
    Corrupt {
        /// The file.
        path: String,
        /// What is wrong.
        why: String,
    },
    /// Built for another aircraft or another `M`.
    #[error("atlas {path} does not match: {why}")]
    Mismatch {
        /// The file.
        path: String,
        /// What differs.
        why: String,
    },
}

/// A fingerprint of the aircraft parameters the cycle depends on (FNV-1a over their bit
/// patterns, rounded to 9 significant digits so that a TOML round trip does not change it).
pub fn fingerprint(a: &Aircraft) -> String {
    let vals = [
        a.mass_kg,
        a.wing_span_m,
        a.wing_area_m2,
        a.cd0,
        a.k_d,
        a.cl_max,
        a.bank_max_rad,
        a.v_min_mps,
        a.thrust_max_n,
        a.solar.eta_sc,
        a.solar.eta_asc,
        a.solar.eta_m,
        a.solar.eta_t,
    ];
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for v in vals {
        let r = format!("{v:.9e}");
        for b in r.bytes() {
            h ^= u64::from(b);
            h = h.wrapping_mul(0x0100_0000_01b3);
        }
    }
    format!("{h:016x}")
}

impl Atlas {
    /// An empty atlas for an aircraft and node count.
    pub fn new(aircraft: &Aircraft, nodes: usize, build: BuildInfo) -> Atlas {
        Atlas {
            format: FORMAT,
            aircraft: fingerprint(aircraft),
            nodes,
            build,
            entries: Vec::new(),
        }
    }

    /// Parse and check an atlas file's text against the aircraft and `M` it must serve.
    pub fn from_text(
        path: &str,
        text: &str,
        aircraft: &Aircraft,
        nodes: usize,
    ) -> Result<Atlas, AtlasError> {
        let corrupt = |why: String| AtlasError::Corrupt {
            path: path.to_string(),
            why,
        };
        let a: Atlas = serde_json::from_str(text).map_err(|e| corrupt(e.to_string()))?;
        if a.format != FORMAT {
            return Err(corrupt(format!(
                "format {} (this build reads {FORMAT})",
                a.format
            )));
        }
        let mismatch = |why: String| AtlasError::Mismatch {
            path: path.to_string(),
            why,
        };
        let fp = fingerprint(aircraft);
        if a.aircraft != fp {
            return Err(mismatch(format!(
                "built for aircraft {}, this aircraft is {fp}",
                a.aircraft
            )));
        }
        if a.nodes != nodes {
            return Err(mismatch(format!(
                "built for M = {}, asked M = {nodes}",
                a.nodes
            )));
        }
        if let Some(i) = a.entries.iter().position(|e| !e.is_consistent(a.nodes)) {
            return Err(corrupt(format!("entry {i} is inconsistent")));
        }
        Ok(a)
    }

    /// Read and check an atlas file (see [`Atlas::from_text`]).
    pub fn load(path: &Path, aircraft: &Aircraft, nodes: usize) -> Result<Atlas, AtlasError> {
        let name = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|e| AtlasError::Corrupt {
            path: name.clone(),
            why: e.to_string(),
        })?;
        Atlas::from_text(&name, &text, aircraft, nodes)
    }

    /// Write the atlas (compact JSON).
    pub fn save(&self, path: &Path) -> std::io::Result<()> {
        let text = serde_json::to_string(self).map_err(std::io::Error::other)?;
        if let Some(d) = path.parent() {
            if !d.as_os_str().is_empty() {
                std::fs::create_dir_all(d)?;
            }
        }
        let tmp = path.with_extension("tmp");
        std::fs::write(&tmp, text)?;
        std::fs::rename(tmp, path)
    }

    /// Whether this atlas serves `problem` (same aircraft and `M`).
    pub fn serves(&self, problem: &CycleProblem) -> bool {
        serves(
            &self.aircraft,
            self.nodes,
            &fingerprint(&problem.model.aircraft),
            problem,
        )
    }

    /// The `k` entries nearest to `problem`'s conditions within [`MAX_SEED_DISTANCE`],
    /// nearest first, as seeds (none when the atlas does not serve the problem: a far entry
    /// costs iterations and brings no better basin). Each entry is compared as stored and
    /// under the problem's symmetries ([`Key::symmetries_to`]: mirrored, and in calm air
    /// turned to the problem's sun azimuth); the nearest image is the seed.
    pub fn nearest(&self, problem: &CycleProblem, k: usize) -> Vec<Seed> {
        if !self.serves(problem) {
            return Vec::new();
        }
        Self::seeds_of(&self.images_near(&Key::of(problem)), k)
    }
}

impl Atlas {
    /// The first `k` of `near` ([`Atlas::images_near`]) as seeds, mapped onto the problem.
    fn seeds_of(near: &[(f64, Symmetry, &Entry)], k: usize) -> Vec<Seed> {
        near.iter()
            .take(k)
            .map(|(dist, sym, e)| {
                let (cycle, _) = sym.cycle(&e.cycle());
                let how = if sym.is_identity() {
                    String::new()
                } else {
                    format!(" {}", sym.describe())
                };
                Seed {
                    label: format!("atlas {:.0} s d {dist:.2}{how}", e.tf_s),
                    cycle,
                }
            })
            .collect()
    }

    /// The entries' nearest images to `key`, nearest first, within [`MAX_SEED_DISTANCE`].
    fn images_near(&self, key: &Key) -> Vec<(f64, Symmetry, &Entry)> {
        let mut d: Vec<(f64, Symmetry, &Entry)> = self
            .entries
            .iter()
            .filter_map(|e| {
                e.key
                    .symmetries_to(key)
                    .into_iter()
                    .map(|s| {
                        let ops = u8::from(s.mirror) + u8::from(s.turn_rad != 0.0);
                        (key.distance(&e.key.mapped(&s)) + 1e-9 * f64::from(ops), s)
                    })
                    .min_by(|a, b| a.0.total_cmp(&b.0))
                    .map(|(dist, s)| (dist, s, e))
            })
            .filter(|(dist, _, _)| *dist <= MAX_SEED_DISTANCE)
            .collect();
        d.sort_by(|a, b| a.0.total_cmp(&b.0));
        d
    }

    /// A cycle blended from the images nearest to the problem's conditions, bracketing
    /// them: starting from the nearest image, up to [`BLEND_STEPS`] times, of the next
    /// [`INTERPOLATION_CANDIDATES`] nearest images of the same turn sense and a `t_f` within a
    /// factor 1.5 the one whose segment from the current point passes closest to the
    /// conditions (in the key's scaled features), with the conditions' projection strictly
    /// inside it and closer than the current point; the current cycle becomes the blend at
    /// that projection (states, controls and `t_f` linearly: the cycles start at the same
    /// heading and share the atlas's `M`). One step per direction of the grid: a condition
    /// between grid hours and grid wind speeds takes two. `None` when no image brackets the
    /// conditions, or the atlas does not serve the problem.
    pub fn interpolated(&self, problem: &CycleProblem) -> Option<Seed> {
        if !self.serves(problem) {
            return None;
        }
        let key = Key::of(problem);
        Self::blend_of(&key, &self.images_near(&key))
    }

    /// [`Atlas::interpolated`] for conditions `key` whose nearest images are `near`.
    fn blend_of(key: &Key, near: &[(f64, Symmetry, &Entry)]) -> Option<Seed> {
        let ft = key.scaled();
        let (d0, sa, a) = near.first()?;
        let (mut cur, _) = sa.cycle(&a.cycle());
        let mut fc = a.key.mapped(sa).scaled();
        let mut dist = *d0;
        let mut parts = vec![format!("{:.0}", a.tf_s)];
        for _ in 0..BLEND_STEPS {
            let mut best: Option<(f64, f64, CycleSolution, [f64; 6], f64)> = None;
            for (_, sb, b) in near.iter().skip(1).take(INTERPOLATION_CANDIDATES) {
                // The geometry first (cheap), the mapped cycle only for a closer segment.
                let ratio = b.tf_s / cur.tf_s;
                if !(1.0 / 1.5..=1.5).contains(&ratio) {
                    continue;
                }
                let fb = b.key.mapped(sb).scaled();
                let ab: [f64; 6] = std::array::from_fn(|i| fb[i] - fc[i]);
                let len2: f64 = ab.iter().map(|v| v * v).sum();
                if len2 < 1e-12 {
                    continue;
                }
                let t = (0..6).map(|i| (ft[i] - fc[i]) * ab[i]).sum::<f64>() / len2;
                if !(0.05..=0.95).contains(&t) {
                    continue;
                }
                let at: [f64; 6] = std::array::from_fn(|i| fc[i] + t * ab[i]);
                let perp = (0..6).map(|i| (ft[i] - at[i]).powi(2)).sum::<f64>().sqrt();
                if perp >= dist - 1e-9 || best.as_ref().is_some_and(|x| perp >= x.0) {
                    continue;
                }
                let (cb, _) = sb.cycle(&b.cycle());
                if cb.turn_sign == cur.turn_sign && cb.controls.len() == cur.controls.len() {
                    best = Some((perp, t, cb, at, b.tf_s));
                }
            }
            let Some((perp, t, cb, at, tf_b)) = best else {
                break;
            };
            cur = blend(&cur, &cb, t);
            fc = at;
            dist = perp;
            parts.push(format!("{tf_b:.0} ({t:.2})"));
        }
        if parts.len() < 2 {
            return None;
        }
        Some(Seed {
            label: format!("atlas blend {} s d {dist:.2}", parts.join(" + ")),
            cycle: cur,
        })
    }

    /// The starts this atlas gives a solve of `problem`: the `k` nearest images
    /// ([`Atlas::nearest`]) and, when `k > 0`, the blend of [`Atlas::interpolated`].
    pub fn starts(&self, problem: &CycleProblem, k: usize) -> Vec<Seed> {
        if k == 0 || !self.serves(problem) {
            return Vec::new();
        }
        let key = Key::of(problem);
        let near = self.images_near(&key);
        let mut out = Self::seeds_of(&near, k);
        out.extend(Self::blend_of(&key, &near));
        out
    }
}

/// How many of the next nearest images [`Atlas::interpolated`] tries as the far end.
pub const INTERPOLATION_CANDIDATES: usize = 8;

/// Blend steps of [`Atlas::interpolated`] (grid directions bridged).
pub const BLEND_STEPS: usize = 2;

/// `(1 - t) a + t b` node by node (same `M` and sense), `t_f` blended too; the result has
/// no multipliers.
fn blend(a: &CycleSolution, b: &CycleSolution, t: f64) -> CycleSolution {
    let mix = |x: f64, y: f64| (1.0 - t) * x + t * y;
    let mut c = a.clone();
    c.tf_s = mix(a.tf_s, b.tf_s);
    let m = c.controls.len();
    c.t_s = (0..=m).map(|k| c.tf_s * k as f64 / m as f64).collect();
    for (x, y) in c.states.iter_mut().zip(&b.states) {
        let (xa, ya) = (x.to_array(), y.to_array());
        *x = State::from_array(std::array::from_fn(|i| mix(xa[i], ya[i])));
    }
    for (u, w) in c.controls.iter_mut().zip(&b.controls) {
        u.mu_rad = mix(u.mu_rad, w.mu_rad);
        u.cl = mix(u.cl, w.cl);
        u.thrust_n = mix(u.thrust_n, w.thrust_n);
    }
    c.avg_net_power_w = mix(a.avg_net_power_w, b.avg_net_power_w);
    c.multipliers = Multipliers::default();
    c.starts = Vec::new();
    c
}

/// The atlases shipped under `params/atlas/` (file name, text), compiled in.
pub const BUILTIN: [(&str, &str); 2] = [
    (
        "params/atlas/paper_glider_m100.json",
        include_str!("../../params/atlas/paper_glider_m100.json"),
    ),
    (
        "params/atlas/paper_glider_m40_companion.json",
        include_str!("../../params/atlas/paper_glider_m40_companion.json"),
    ),
];

/// Whether an atlas built for the aircraft fingerprint `aircraft` and `nodes` serves
/// `problem`, whose aircraft's fingerprint is `problem_fp`.
fn serves(aircraft: &str, nodes: usize, problem_fp: &str, problem: &CycleProblem) -> bool {
    nodes == problem.ocp.nodes && aircraft == problem_fp
}

/// What an atlas file says it serves: read without its entries, to pick the one shipped
/// atlas to parse.
#[derive(Deserialize)]
struct Header {
    format: u32,
    aircraft: String,
    nodes: usize,
}

/// The shipped atlas that serves `problem` (same aircraft and `M`), parsed once when first
/// asked for (the others are never parsed); `None` when none does (then the solve runs
/// without atlas entries).
pub fn builtin_for(problem: &CycleProblem) -> Option<&'static Atlas> {
    static HEADERS: std::sync::OnceLock<Vec<Option<Header>>> = std::sync::OnceLock::new();
    static PARSED: [std::sync::OnceLock<Option<Atlas>>; BUILTIN.len()] =
        [const { std::sync::OnceLock::new() }; BUILTIN.len()];
    let headers = HEADERS.get_or_init(|| {
        BUILTIN
            .iter()
            .map(|(_, text)| serde_json::from_str::<Header>(text).ok())
            .collect()
    });
    let fp = fingerprint(&problem.model.aircraft);
    let i = headers.iter().position(|h| {
        h.as_ref()
            .is_some_and(|h| h.format == FORMAT && serves(&h.aircraft, h.nodes, &fp, problem))
    })?;
    PARSED[i]
        .get_or_init(|| {
            let (name, text) = BUILTIN[i];
            Atlas::from_text(name, text, &problem.model.aircraft, problem.ocp.nodes)
                .ok()
                .filter(|a| !a.entries.is_empty())
        })
        .as_ref()
}

/// The starts of the shipped atlas that serves `problem` ([`builtin_for`], [`Atlas::starts`]:
/// the `k` nearest entries and a blend); none when no shipped atlas serves it.
pub fn builtin_seeds(problem: &CycleProblem, k: usize) -> Vec<Seed> {
    builtin_for(problem)
        .map(|a| a.starts(problem, k))
        .unwrap_or_default()
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used)]
    use super::*;

    #[test]
    fn the_fingerprint_tells_aircraft_apart() {
        let a = Aircraft::paper();
        let mut b = a;
        b.mass_kg += 0.1;
        assert_eq!(fingerprint(&a), fingerprint(&Aircraft::paper()));
        assert_ne!(fingerprint(&a), fingerprint(&b));
    }

    #[test]
    fn each_shipped_atlas_is_whole_and_serves_its_own_node_count_only() {
        use crate::physics::wind::{WindField, WindProfile};
        let ac = Aircraft::paper();
        let problem = |nodes: usize| {
            let mut ocp = super::super::OcpSettings::for_aircraft(&ac);
            ocp.nodes = nodes;
            let wind = WindField::new(WindProfile::PowerLaw {
                v_ref_mps: 8.0,
                h_ref_m: 20.0,
                exponent: 0.25,
            });
            let sun = crate::physics::sun::paper_sun(45.0, 180.0, 18.0);
            super::super::problem_with_sun(ac, wind, &sun, 1.0, ocp)
        };
        for (name, text) in BUILTIN {
            let a: Atlas = serde_json::from_str(text).expect(name);
            let checked = Atlas::from_text(name, text, &ac, a.nodes).expect(name);
            assert!(!checked.entries.is_empty(), "{name}");
            // The lazily parsed one for its M is this file.
            let got = builtin_for(&problem(a.nodes)).expect(name);
            assert_eq!(got.entries.len(), a.entries.len(), "{name}");
            assert_eq!(got.nodes, a.nodes);
        }
        assert!(builtin_for(&problem(37)).is_none());
    }

    #[test]
    fn a_power_law_key_does_not_depend_on_the_reference_height_alone() {
        use crate::physics::wind::{WindField, WindProfile};
        let w1 = WindField::new(WindProfile::PowerLaw {
            v_ref_mps: 8.0,
            h_ref_m: 20.0,
            exponent: 0.25,
        });
        // The same profile written at H_R = 40 m.
        let w2 = WindField::new(WindProfile::PowerLaw {
            v_ref_mps: 8.0 * 2f64.powf(0.25),
            h_ref_m: 40.0,
            exponent: 0.25,
        });
        let ac = crate::physics::dynamics::Aircraft::paper();
        let ocp = super::super::OcpSettings::for_aircraft(&ac);
        let sun = crate::physics::sun::paper_sun(45.0, 180.0, 18.0);
        let p1 = super::super::problem_with_sun(ac, w1, &sun, 1.0, ocp.clone());
        let p2 = super::super::problem_with_sun(ac, w2, &sun, 1.0, ocp);
        let (k1, k2) = (Key::of(&p1), Key::of(&p2));
        assert!(k1.distance(&k2) < 1e-6, "{k1:?} {k2:?}");
        assert!((k1.exponent - 0.25).abs() < 1e-6 && (k1.v20_mps - 8.0).abs() < 1e-6);
    }

    #[test]
    fn an_entry_serves_its_mirror_image_and_in_calm_air_every_sun_azimuth() {
        use crate::physics::wind::{WindField, WindProfile};
        let ac = Aircraft::paper();
        let mut ocp = super::super::OcpSettings::for_aircraft(&ac);
        ocp.nodes = 30;
        let sun = crate::physics::sun::paper_sun(45.0, 180.0, 8.0);
        let wind = |v: f64| {
            WindField::new(WindProfile::PowerLaw {
                v_ref_mps: v,
                h_ref_m: 20.0,
                exponent: 0.25,
            })
        };
        let sqp = super::super::SqpSettings {
            multistart: false,
            ..Default::default()
        };
        for v in [8.0, 0.0] {
            let p = super::super::problem_with_sun(ac, wind(v), &sun, 1.0, ocp.clone());
            let sol = super::super::solve_cycle(&p, &sqp, None).unwrap();
            let mut atlas = Atlas::new(&ac, 30, BuildInfo::default());
            atlas.entries.push(Entry::from_solution(Key::of(&p), &sol));
            // The same conditions with the sun mirrored across the wind axis.
            let mut q = p.clone();
            q.sun_dir[1] = -q.sun_dir[1];
            let seeds = atlas.nearest(&q, 1);
            assert_eq!(seeds.len(), 1);
            if v > 0.0 {
                assert!(seeds[0].label.contains("mirrored"), "{}", seeds[0].label);
                assert_eq!(seeds[0].cycle.turn_sign, -sol.turn_sign);
            } else {
                // Calm: the mirror or a turn of the same sense, both exact.
                let l = &seeds[0].label;
                assert!(l.contains("mirrored") || l.contains("turned"), "{l}");
            }
            assert!(seeds[0].label.contains("d 0.00"), "{}", seeds[0].label);
            if v == 0.0 {
                // Calm: the sun turned 100 deg round is served by a turned entry.
                let mut r = p.clone();
                let t = Symmetry {
                    mirror: false,
                    turn_rad: 100f64.to_radians(),
                };
                r.sun_dir = t.vector(p.sun_dir);
                let seeds = atlas.nearest(&r, 1);
                assert!(seeds[0].label.contains("turned"), "{}", seeds[0].label);
                assert!(seeds[0].label.contains("d 0.00"), "{}", seeds[0].label);
                let chk = super::super::search::reintegrate(&r, &seeds[0].cycle, 4);
                let own = super::super::search::reintegrate(&p, &sol, 4);
                // The turn applied differs from 100 deg by at most half an interval's turn.
                assert!(
                    (chk.avg_net_power_w - own.avg_net_power_w).abs() < 1.0,
                    "{} W against {} W",
                    chk.avg_net_power_w,
                    own.avg_net_power_w
                );
            } else {
                // In wind no turn is a symmetry.
                let mut r = p.clone();
                r.sun_dir = Symmetry {
                    mirror: false,
                    turn_rad: 1.0,
                }
                .vector(p.sun_dir);
                let seeds = atlas.nearest(&r, 1);
                assert!(seeds.is_empty() || !seeds[0].label.contains("turned"));
            }
        }
    }

    #[test]
    fn a_condition_between_two_entries_gets_their_blend_and_one_outside_does_not() {
        use crate::physics::wind::{WindField, WindProfile};
        let ac = Aircraft::paper();
        let mut ocp = super::super::OcpSettings::for_aircraft(&ac);
        ocp.nodes = 30;
        let sun = crate::physics::sun::paper_sun(45.0, 180.0, 18.0);
        let problem = |v: f64| {
            let wind = WindField::new(WindProfile::PowerLaw {
                v_ref_mps: v,
                h_ref_m: 20.0,
                exponent: 0.25,
            });
            super::super::problem_with_sun(ac, wind, &sun, 1.0, ocp.clone())
        };
        let sqp = super::super::SqpSettings {
            multistart: false,
            ..Default::default()
        };
        let mut atlas = Atlas::new(&ac, 30, BuildInfo::default());
        let mut sols = Vec::new();
        for v in [6.0, 10.0] {
            let p = problem(v);
            let sol = super::super::solve_cycle(&p, &sqp, None).unwrap();
            assert!(sol.converged);
            atlas.entries.push(Entry::from_solution(Key::of(&p), &sol));
            sols.push(sol);
        }
        assert_eq!(sols[0].turn_sign, sols[1].turn_sign);
        // A quarter of the way from 6 to 10 m/s (the mirror images are as near, and each
        // bracket is tried from the nearest image).
        let seed = atlas.interpolated(&problem(7.0)).expect("a blend");
        assert!(seed.label.contains("blend"), "{}", seed.label);
        let c = &seed.cycle;
        let (a, b) = (sols[0].tf_s, sols[1].tf_s);
        assert!(
            c.tf_s >= a.min(b) - 1e-6 && c.tf_s <= a.max(b) + 1e-6,
            "{} between {a} and {b}",
            c.tf_s
        );
        let t = (c.tf_s - a) / (b - a);
        if (b - a).abs() > 0.1 {
            assert!((t - 0.25).abs() < 0.05, "blend weight {t}");
        }
        assert_eq!(c.states.len(), 31);
        assert_eq!(c.controls.len(), 30);
        assert!(c.multipliers.eq.is_empty());
        let tw = 0.25;
        let h = (1.0 - tw) * sols[0].states[5].h_m + tw * sols[1].states[5].h_m;
        assert!(
            (c.states[5].h_m - h).abs() < 1e-3,
            "{} against {h}",
            c.states[5].h_m
        );
        // It is among the atlas's starts, after the nearest entries.
        let st = atlas.starts(&problem(7.0), 1);
        assert_eq!(st.len(), 2);
        assert!(st[1].label.contains("blend"));
        assert_eq!(atlas.starts(&problem(7.0), 0).len(), 0);
        // Outside the two entries' wind speeds nothing brackets the conditions.
        assert!(atlas.interpolated(&problem(12.0)).is_none());
        assert!(atlas.interpolated(&problem(5.0)).is_none());
    }
}
