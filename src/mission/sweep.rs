//! The day sweep (section 4.3.1, Figs. 17-18): optimal cycles at a set of solar times of one
//! day, with and without dynamic soaring, each warm-started from its neighbour in both
//! directions through the day, the better cycle kept at each time.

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
/// from the multistart, every [`COLD_EVERY`]-th also from the multistart), then, unless `Cold`, backward from the last time to the first, each
/// from the better cycle of the next time (the last from the first time's, the day being
/// periodic), keeping at each time the better of the two. `tick` is called once per time
/// of each pass.
fn chain<S: CycleSolver>(
    solver: &S,
    site: &DaySite,
    times: &[f64],
    with_wind: bool,
    policy: WarmPolicy,
    tick: &(dyn Fn() + Sync),
) -> Result<Vec<CycleSummary>, MissionError> {
    let mut best: Vec<(CycleSummary, S::Warm)> = Vec::with_capacity(times.len());
    for (i, &t) in times.iter().enumerate() {
        let when = conditions(site, t, with_wind);
        let w = match policy {
            WarmPolicy::Neighbour | WarmPolicy::NeighbourFallback => best.last().map(|b| &b.1),
            WarmPolicy::Cold => None,
        };
        let (mut sum, mut next) = solver.solve(&when, w)?;
        let fallback = policy == WarmPolicy::NeighbourFallback && !sum.converged;
        if w.is_some() && (fallback || i % COLD_EVERY == 0) {
            let (cold_sum, cold_next) = solver.solve(&when, None)?;
            if solver.better(&cold_sum, &sum) {
                (sum, next) = (cold_sum, cold_next);
            }
        }
        best.push((sum, next));
        tick();
    }
    if policy != WarmPolicy::Cold && times.len() > 1 {
        let n = times.len();
        for i in (0..n).rev() {
            let when = conditions(site, times[i], with_wind);
            let from = best[(i + 1) % n].1.clone();
            let (sum, next) = solver.solve(&when, Some(&from))?;
            if solver.better(&sum, &best[i].0) {
                best[i] = (sum, next);
            }
            tick();
        }
    }
    Ok(best.into_iter().map(|b| b.0).collect())
}

/// Solves a sweep of `times` runs per chain (both passes unless `Cold`), for progress bars.
pub fn solves_per_chain(times: usize, policy: WarmPolicy) -> usize {
    if policy == WarmPolicy::Cold || times < 2 {
        times
    } else {
        2 * times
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
