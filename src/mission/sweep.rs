//! The day sweep (section 4.3.1, Figs. 17-18): optimal cycles at a set of solar times of one
//! day, with and without dynamic soaring, each warm-started from its neighbour in both
//! directions through the day and from its symmetric images, the better cycle kept at each
//! time.

use crate::mission::budget::{size_from_table, PowerTable, Sizing};
use crate::mission::cycle::{CycleConditions, CycleSolver, CycleSummary, MissionError};
use crate::physics::battery::PowerSystem;
use crate::physics::sun::{paper_sun, Sun};
use serde::{Deserialize, Serialize};

/// The site and day of a sweep.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct DaySite {
    /// Latitude, deg.
    pub lat_deg: f64,
    /// Day of the year `nd` (eq. 2).
    pub day: f64,
    /// Irradiance attenuation factor, 0..1.
    pub attenuation: f64,
    /// Direction the wind blows FROM, rad clockwise from north.
    pub wind_from_rad: f64,
}

impl DaySite {
    /// The paper's sun (eqs. 2-3) at solar time `t_h`, attenuated.
    pub fn sun(&self, t_h: f64) -> Sun {
        paper_sun(self.lat_deg, self.day, t_h).attenuated(self.attenuation)
    }
}

/// How the sweep starts its solves.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum WarmPolicy {
    /// Multistart at the first time, then each time from its neighbour.
    Neighbour,
    /// As `Neighbour`, but a warm solve that does not converge is repeated with the
    /// multistart and the better of the two kept (slower, more robust).
    NeighbourFallback,
    /// Multistart at every time.
    Cold,
}

/// One time of the sweep.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DayPoint {
    /// Solar time, h.
    pub solar_time_h: f64,
    /// Sun elevation, deg.
    pub sun_elevation_deg: f64,
    /// Normal irradiance after attenuation, W/m^2.
    pub irradiance_w_m2: f64,
    /// With dynamic soaring.
    pub ds: CycleSummary,
    /// Without wind (same aircraft, same sun).
    pub no_ds: Option<CycleSummary>,
}

/// A whole day.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DaySweep {
    /// Site and day.
    pub site: DaySite,
    /// Times in increasing order.
    pub points: Vec<DayPoint>,
}

impl DaySweep {
    fn pick(&self, ds: bool) -> impl Iterator<Item = (f64, &CycleSummary)> {
        self.points.iter().filter_map(move |p| {
            let c = if ds { Some(&p.ds) } else { p.no_ds.as_ref() };
            c.map(|c| (p.solar_time_h, c))
        })
    }

    /// The `P_sp(t)` table of the DS (`ds = true`) or no-DS cycles.
    pub fn table(&self, ds: bool) -> Result<PowerTable, MissionError> {
        let (t, p): (Vec<f64>, Vec<f64>) = self.pick(ds).map(|(t, c)| (t, c.p_sp_w())).unzip();
        Ok(PowerTable::new(t, p)?)
    }

    /// Largest thrust power flown over the day, W.
    pub fn p_thrust_max_w(&self, ds: bool) -> f64 {
        self.pick(ds)
            .map(|(_, c)| c.p_thrust_max_w)
            .fold(0.0, f64::max)
    }

    /// Number of cycles that did not converge.
    pub fn unconverged(&self) -> usize {
        self.points
            .iter()
            .flat_map(|p| std::iter::once(&p.ds).chain(p.no_ds.as_ref()))
            .filter(|c| !c.converged)
            .count()
    }

    /// Eqs. 16-19 for the DS or no-DS day.
    pub fn sizing(
        &self,
        ds: bool,
        eta_m: f64,
        eta_t: f64,
        ps: &PowerSystem,
    ) -> Result<Sizing, MissionError> {
        Ok(size_from_table(
            &self.table(ds)?,
            self.p_thrust_max_w(ds),
            eta_m,
            eta_t,
            ps,
        ))
    }
}

/// Solar times `0, step, 2 step, ...` below 24 h.
pub fn times_of_day(step_h: f64) -> Result<Vec<f64>, MissionError> {
    if !(step_h.is_finite() && (0.05..=24.0).contains(&step_h)) {
        return Err(MissionError::Invalid(format!(
            "time step {step_h} h (allowed 0.05 ..= 24)"
        )));
    }
    let n = (24.0 / step_h - 1e-9).ceil() as usize;
    Ok((0..n).map(|k| k as f64 * step_h).collect())
}

fn conditions(site: &DaySite, t: f64, with_wind: bool) -> CycleConditions {
    CycleConditions {
        solar_time_h: t,
        sun: site.sun(t),
        with_wind,
    }
}

/// Every this many times the forward pass of a warm-started sweep also runs the cold
/// multistart and keeps the better cycle: a neighbour's cycle can hold the chain in its basin
/// across sunrise and sunset, where the best cycle changes shape.
pub const COLD_EVERY: usize = 2;

/// One chain of solves through `times`: forward, each time from its neighbour (the first
/// from the multistart, every [`COLD_EVERY`]-th also from the multistart, or, when a symmetry
/// maps an earlier lit time's problem onto its own, from that time's mapped cycle), then, unless
/// `Cold`, backward from the last time to the first, each from the better cycle of the next
/// time (the last from the first time's, the day being periodic), keeping at each time the
/// better of the two (from that cycle alone, [`CycleSolver::solve_from`]: the first pass has
/// tried the other starts at each time). Last, each lit time is solved once more from the image of another
/// time's cycle when a symmetry of the problem maps that time's problem onto its own
/// ([`CycleSolver::image`]: on a day with the wind along the meridian the morning and evening
/// suns are mirror images, and without wind every sun of the same elevation is a turned
/// image), keeping the better. `tick` is called once per time of each pass.
///
/// The dark times ([`CycleConditions::is_dark`]) all pose one problem, so the chain keeps one
/// best dark cycle: a dark time whose start would be a dark cycle (its neighbour is dark, or
/// the policy is `Cold`) takes it without a solve; one next to a lit time is solved from that
/// neighbour's cycle, a start the other dark times do not have. At the end of each pass every
/// dark time gets the best dark cycle.
fn chain<S: CycleSolver>(
    solver: &S,
    site: &DaySite,
    times: &[f64],
    with_wind: bool,
    policy: WarmPolicy,
    tick: &(dyn Fn() + Sync),
) -> Result<Vec<CycleSummary>, MissionError> {
    // The conditions of each time, and whether it is dark, computed once.
    let whens: Vec<CycleConditions> = times
        .iter()
        .map(|&t| conditions(site, t, with_wind))
        .collect();
    let dark_at: Vec<bool> = whens.iter().map(CycleConditions::is_dark).collect();
    let n = times.len();
    let mut best: Vec<(CycleSummary, S::Warm)> = Vec::with_capacity(n);
    // Index (into `best`) of the best dark cycle so far.
    let mut dark: Option<usize> = None;
    let keep_dark = |best: &Vec<(CycleSummary, S::Warm)>, i: usize, dark: &mut Option<usize>| {
        if dark.is_none_or(|j| solver.better(&best[i].0, &best[j].0)) {
            *dark = Some(i);
        }
    };
    // The image, for lit time `i`, of the cycle of the first other lit time in `js` whose
    // problem a symmetry maps onto `i`'s.
    let image_of = |best: &Vec<(CycleSummary, S::Warm)>, i: usize, js: std::ops::Range<usize>| {
        if dark_at[i] {
            return None;
        }
        js.filter(|&j| j != i && !dark_at[j])
            .find_map(|j| solver.image(&best[j].1, &whens[j], &whens[i]))
    };
    for i in 0..n {
        let when = &whens[i];
        let neighbour_dark = i > 0 && dark_at[i - 1];
        if let (true, Some(j)) = (dark_at[i], dark) {
            if neighbour_dark || policy == WarmPolicy::Cold {
                best.push(best[j].clone());
                tick();
                continue;
            }
        }
        let w = match policy {
            WarmPolicy::Neighbour | WarmPolicy::NeighbourFallback => best.last().map(|b| &b.1),
            WarmPolicy::Cold => None,
        };
        let (mut sum, mut next) = solver.solve(when, w)?;
        let fallback = policy == WarmPolicy::NeighbourFallback && !sum.converged;
        // The multistart of a dark time has run already when a dark cycle is known.
        let cold_known = dark_at[i] && dark.is_some();
        if w.is_some() && (fallback || (i % COLD_EVERY == 0 && !cold_known)) {
            // A time that is the image of an earlier lit one (the evening of a morning the
            // pass has solved, with its multistart) starts from that time's mapped cycle
            // instead of a multistart of its own.
            let image = (!fallback).then(|| image_of(&best, i, 0..i)).flatten();
            let (cold_sum, cold_next) = match &image {
                Some(m) => solver.solve_from(when, m)?,
                None => solver.solve(when, None)?,
            };
            if solver.better(&cold_sum, &sum) {
                (sum, next) = (cold_sum, cold_next);
            }
        }
        best.push((sum, next));
        if dark_at[i] {
            keep_dark(&best, i, &mut dark);
        }
        tick();
    }
    let spread_dark = |best: &mut Vec<(CycleSummary, S::Warm)>, dark: Option<usize>| {
        if let Some(j) = dark {
            let d = best[j].clone();
            for (i, b) in best.iter_mut().enumerate() {
                if i != j && dark_at[i] && solver.better(&d.0, &b.0) {
                    *b = d.clone();
                }
            }
        }
    };
    spread_dark(&mut best, dark);
    if policy != WarmPolicy::Cold && n > 1 {
        for i in (0..n).rev() {
            let from_i = (i + 1) % n;
            if dark_at[i] && dark_at[from_i] {
                tick();
                continue;
            }
            let from = best[from_i].1.clone();
            let (sum, next) = solver.solve_from(&whens[i], &from)?;
            if solver.better(&sum, &best[i].0) {
                best[i] = (sum, next);
                if dark_at[i] {
                    keep_dark(&best, i, &mut dark);
                }
            }
            tick();
        }
        spread_dark(&mut best, dark);
    }
    // The images: each lit time once more from the cycle of another time whose problem a
    // symmetry maps onto its own (the evening from the morning, say), when there is one.
    if n > 1 {
        for i in 0..n {
            if let Some(w) = image_of(&best, i, 0..n) {
                let (sum, next) = solver.solve_from(&whens[i], &w)?;
                if solver.better(&sum, &best[i].0) {
                    best[i] = (sum, next);
                }
            }
            tick();
        }
    }
    Ok(best.into_iter().map(|b| b.0).collect())
}

/// Ticks of a sweep of `times` per chain (the forward pass, the backward one unless `Cold`,
/// the images' pass), for progress bars.
pub fn solves_per_chain(times: usize, policy: WarmPolicy) -> usize {
    if times < 2 {
        times
    } else if policy == WarmPolicy::Cold {
        2 * times
    } else {
        3 * times
    }
}

/// Optimise the cycle at each of `times` (solar hours, increasing), with dynamic soaring and,
/// when `with_no_ds`, without wind, forward and backward through the times (see [`chain`]).
/// The DS and no-DS chains run in parallel (rayon); `tick` is called once per solve
/// ([`solves_per_chain`] per chain).
pub fn day_sweep<S: CycleSolver>(
    solver: &S,
    site: &DaySite,
    times: &[f64],
    with_no_ds: bool,
    policy: WarmPolicy,
    tick: &(dyn Fn() + Sync),
) -> Result<DaySweep, MissionError> {
    if times.is_empty() {
        return Err(MissionError::Invalid("no times to sweep".into()));
    }
    let (ds, no_ds) = rayon::join(
        || chain(solver, site, times, true, policy, tick),
        || {
            if with_no_ds {
                chain(solver, site, times, false, policy, tick).map(Some)
            } else {
                Ok(None)
            }
        },
    );
    let ds = ds?;
    let no_ds = no_ds?;
    let points = times
        .iter()
        .enumerate()
        .zip(ds)
        .map(|((i, &t), ds)| {
            let sun = site.sun(t);
            DayPoint {
                solar_time_h: t,
                sun_elevation_deg: sun.elevation_rad().to_degrees(),
                irradiance_w_m2: sun.irradiance_w_m2,
                ds,
                no_ds: no_ds.as_ref().and_then(|v| v.get(i).cloned()),
            }
        })
        .collect();
    Ok(DaySweep {
        site: *site,
        points,
    })
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used)]
    use super::*;
    use crate::physics::energy::EnergyTotals;
    use std::sync::atomic::{AtomicUsize, Ordering};

    /// A solver whose cycle power is the warm start's plus one at dark times (a warm start
    /// improves on itself), and the sun's elevation by day; it counts dark solves.
    struct Counting {
        dark_solves: AtomicUsize,
    }

    /// Day 180 at 45 deg N, wind from the north, whole hours.
    fn paper_day() -> (DaySite, Vec<f64>) {
        let site = DaySite {
            lat_deg: 45.0,
            day: 180.0,
            attenuation: 1.0,
            wind_from_rad: 0.0,
        };
        (site, times_of_day(1.0).unwrap())
    }

    fn summary(p_w: f64) -> CycleSummary {
        CycleSummary {
            status: "converged".into(),
            converged: true,
            tf_s: 10.0,
            energy: EnergyTotals {
                sun_j: 10.0 * p_w,
                thrust_j: 0.0,
                wind_j: 0.0,
                drag_j: 0.0,
            },
            p_thrust_max_w: 0.0,
            min_clearance_m: 1.0,
            iterations: 1,
            solve_ms: 0.0,
            turn_sign: 1.0,
            trajectory: Vec::new(),
        }
    }

    impl CycleSolver for Counting {
        type Warm = f64;
        fn solve(
            &self,
            when: &CycleConditions,
            warm: Option<&f64>,
        ) -> Result<(CycleSummary, f64), MissionError> {
            let p = if when.is_dark() {
                self.dark_solves.fetch_add(1, Ordering::SeqCst);
                warm.copied().unwrap_or(0.0) + 1.0
            } else {
                when.sun.elevation_rad().to_degrees()
            };
            Ok((summary(p), p))
        }
    }

    #[test]
    fn dark_times_share_one_cycle_and_are_solved_only_next_to_lit_ones() {
        let (site, times) = paper_day();
        let dark: Vec<bool> = times
            .iter()
            .map(|&t| conditions(&site, t, true).is_dark())
            .collect();
        let n_dark = dark.iter().filter(|d| **d).count();
        assert!((6..=12).contains(&n_dark), "{n_dark} dark hours");
        let s = Counting {
            dark_solves: AtomicUsize::new(0),
        };
        let sweep = day_sweep(&s, &site, &times, false, WarmPolicy::Neighbour, &|| {}).unwrap();
        // Solved: the first dark time cold, the one after sunset from its lit neighbour (the
        // forward pass), the one before sunrise from its lit neighbour (the backward pass).
        assert_eq!(s.dark_solves.load(Ordering::SeqCst), 3);
        let dark_p: Vec<f64> = sweep
            .points
            .iter()
            .zip(&dark)
            .filter(|(_, d)| **d)
            .map(|(p, _)| p.ds.p_sp_w())
            .collect();
        let best = dark_p.iter().copied().fold(f64::MIN, f64::max);
        assert!(
            dark_p.iter().all(|p| (p - best).abs() < 1e-12),
            "{dark_p:?}"
        );
        // The best dark cycle came from a lit neighbour's start (elevation + 1), not the cold 1.
        assert!(best > 1.0, "{best}");
        let lit_ok = sweep
            .points
            .iter()
            .zip(&dark)
            .filter(|(_, d)| !**d)
            .all(|(p, _)| (p.ds.p_sp_w() - p.sun_elevation_deg).abs() < 1e-9);
        assert!(lit_ok);
        // The cold policy solves one dark time only.
        let c = Counting {
            dark_solves: AtomicUsize::new(0),
        };
        day_sweep(&c, &site, &times, false, WarmPolicy::Cold, &|| {}).unwrap();
        assert_eq!(c.dark_solves.load(Ordering::SeqCst), 1);
    }

    /// Lit cycles worth the sun's elevation, or 10 W more from a mirrored start; the times
    /// `t` and `24 - t` are each other's images. It records the times of its multistarts.
    #[derive(Default)]
    struct Mirrored {
        cold_at: std::sync::Mutex<Vec<f64>>,
    }

    impl CycleSolver for Mirrored {
        type Warm = (f64, bool);
        fn solve(
            &self,
            when: &CycleConditions,
            warm: Option<&(f64, bool)>,
        ) -> Result<(CycleSummary, (f64, bool)), MissionError> {
            if warm.is_none() {
                self.cold_at.lock().unwrap().push(when.solar_time_h);
            }
            let bonus = if warm.is_some_and(|w| w.1) { 10.0 } else { 0.0 };
            let p = when.sun.elevation_rad().to_degrees() + bonus;
            Ok((summary(p), (p, false)))
        }
        fn image(
            &self,
            warm: &(f64, bool),
            from: &CycleConditions,
            to: &CycleConditions,
        ) -> Option<(f64, bool)> {
            ((from.solar_time_h + to.solar_time_h - 24.0).abs() < 1e-9).then_some((warm.0, true))
        }
    }

    #[test]
    fn each_lit_time_is_solved_again_from_its_image() {
        let (site, times) = paper_day();
        let ticks = AtomicUsize::new(0);
        let tick = || {
            ticks.fetch_add(1, Ordering::SeqCst);
        };
        let solver = Mirrored::default();
        let sweep = day_sweep(&solver, &site, &times, false, WarmPolicy::Neighbour, &tick).unwrap();
        assert_eq!(
            ticks.load(Ordering::SeqCst),
            solves_per_chain(times.len(), WarmPolicy::Neighbour)
        );
        for p in &sweep.points {
            if p.sun_elevation_deg <= 0.0 {
                continue;
            }
            let gain = p.ds.p_sp_w() - p.sun_elevation_deg;
            let expect = if p.solar_time_h == 12.0 { 0.0 } else { 10.0 };
            assert!((gain - expect).abs() < 1e-9, "{} h: {gain}", p.solar_time_h);
        }
        // The afternoon, the image of the morning the forward pass has solved, runs no
        // multistart of its own; the morning runs one every other hour.
        let cold = solver.cold_at.lock().unwrap().clone();
        assert!(cold.iter().all(|&t| t <= 12.0 || t >= 20.0), "{cold:?}");
        assert!(cold.contains(&6.0) && cold.contains(&8.0), "{cold:?}");
    }
}
