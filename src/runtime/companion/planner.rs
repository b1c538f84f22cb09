//! The thin adapter between the companion and the optimiser (`dynsoar::optim`): builds the
//! cycle problem for the current conditions, solves it with a wall-clock deadline (called on
//! a blocking worker, never on the MAVLink task), and turns a converged solution into a
//! [`Plan`]. A solution that did not converge never becomes a plan.

use super::plan::Plan;
use crate::config::aircraft::AircraftFile;
use crate::optim::atlas::Atlas;
use crate::optim::starts::{solve_with_starts, Seed, StartStrategy};
use crate::optim::{
    problem_with_sun, solve_cycle, CycleProblem, CycleSolution, Objective, OcpSettings, SqpSettings,
};
use crate::physics::sun::Sun;
use crate::physics::wind::WindField;
use std::time::Instant;

/// What to plan for.
#[derive(Debug, Clone)]
pub struct PlanRequest {
    /// The aircraft.
    pub aircraft: AircraftFile,
    /// Estimated wind (power law in the wind frame, FROM direction).
    pub wind: WindField,
    /// The sun (ENU) before attenuation.
    pub sun: Sun,
    /// Estimated attenuation factor.
    pub attenuation: f64,
    /// Wingtip clearance for the optimiser's eq. 36, m.
    pub h_clearance_m: f64,
    /// Air density the cycle is flown in (ISA at the site's altitude), kg/m^3.
    pub air_density_kg_m3: f64,
    /// Collocation nodes.
    pub nodes: usize,
    /// Control-smoothness penalty weight, W (`OcpSettings::control_rate_weight_w`).
    pub control_rate_weight_w: f64,
    /// Objective of the cycle (`DS_OBJ`).
    pub objective: Objective,
    /// SQP iteration limit.
    pub max_iter: usize,
    /// Wall-clock deadline.
    pub deadline: Instant,
    /// Also solve the no-wind comparison.
    pub with_no_wind: bool,
    /// Battery state of charge at request (recorded in the plan).
    pub soc: f64,
    /// Warm start of the DS cycle.
    pub warm: Option<Warm>,
    /// Warm start of the no-wind comparison.
    pub warm_no_wind: Option<Warm>,
    /// With a warm start: run the full search anyway (the cold multistart, with the warm
    /// start and the atlas among its starts) instead of a fast re-plan from the warm start.
    pub full_search: bool,
}

/// What the worker hands back.
#[derive(Debug, Clone)]
pub struct PlanOutcome {
    /// The plan, only when the solve converged.
    pub plan: Option<Plan>,
    /// Average net power of the no-wind comparison, W, when solved and converged.
    pub no_wind_power_w: Option<f64>,
    /// A line for STATUSTEXT / logs.
    pub message: String,
    /// Wall time of the whole request, ms.
    pub solve_ms: f64,
    /// Warm start for the next request.
    pub warm: Option<Warm>,
    /// Warm start of the no-wind comparison for the next request.
    pub warm_no_wind: Option<Warm>,
}

/// The optimiser's own solution kept for warm starts.
#[derive(Debug, Clone)]
pub struct Warm(CycleSolution);

/// A converged cycle as stored in the warm-start cache file (JSON): enough for
/// `solve_cycle`'s warm start (states, controls, `t_f`, turn sign, multipliers).
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
pub struct WarmRecord {
    /// `t_f`, s.
    pub tf_s: f64,
    /// Node times.
    pub t_s: Vec<f64>,
    /// Node states.
    pub states: Vec<crate::physics::dynamics::State<f64>>,
    /// Interval controls.
    pub controls: Vec<crate::physics::dynamics::Control<f64>>,
    /// Turn sign.
    pub turn_sign: f64,
    /// Multipliers `[eq, ineq, lower, upper]`.
    pub multipliers: [Vec<f64>; 4],
    /// Average net power found, W (informative).
    pub avg_net_power_w: f64,
}

/// The warm-start cache: the last converged DS cycle and no-wind cycle. It only seeds the
/// next solve; nothing from it is flown without a converged re-solve.
#[derive(Debug, Clone, Default, serde::Serialize, serde::Deserialize)]
pub struct WarmCache {
    /// DS cycle.
    pub ds: Option<WarmRecord>,
    /// No-wind comparison.
    pub no_wind: Option<WarmRecord>,
}

impl Warm {
    /// For the cache file.
    pub fn record(&self) -> WarmRecord {
        let s = &self.0;
        WarmRecord {
            tf_s: s.tf_s,
            t_s: s.t_s.clone(),
            states: s.states.clone(),
            controls: s.controls.clone(),
            turn_sign: s.turn_sign,
            multipliers: [
                s.multipliers.eq.clone(),
                s.multipliers.ineq.clone(),
                s.multipliers.lower.clone(),
                s.multipliers.upper.clone(),
            ],
            avg_net_power_w: s.avg_net_power_w,
        }
    }

    /// From a cache record (None if inconsistent).
    pub fn from_record(r: WarmRecord) -> Option<Warm> {
        let m = r.controls.len();
        if m < 2 || r.states.len() != m + 1 || !r.tf_s.is_finite() || r.tf_s <= 0.0 {
            return None;
        }
        let [eq, ineq, lower, upper] = r.multipliers;
        Some(Warm(CycleSolution {
            status: crate::optim::SolveStatus::Converged,
            converged: true,
            tf_s: r.tf_s,
            t_s: r.t_s,
            states: r.states,
            controls: r.controls,
            energy: Default::default(),
            energy_closure_j: 0.0,
            avg_net_power_w: r.avg_net_power_w,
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
            turn_sign: r.turn_sign,
            substeps: 0,
            starts: Vec::new(),
            multipliers: crate::optim::Multipliers {
                eq,
                ineq,
                lower,
                upper,
            },
        }))
    }
}

/// Read a cache file (None when missing or unreadable).
pub fn read_cache(path: &std::path::Path) -> Option<WarmCache> {
    let text = std::fs::read_to_string(path).ok()?;
    serde_json::from_str(&text).ok()
}

/// Write a cache file (atomic rename).
pub fn write_cache(path: &std::path::Path, c: &WarmCache) -> std::io::Result<()> {
    let text = serde_json::to_string(c).map_err(std::io::Error::other)?;
    if let Some(d) = path.parent() {
        if !d.as_os_str().is_empty() {
            std::fs::create_dir_all(d)?;
        }
    }
    let tmp = path.with_extension("tmp");
    std::fs::write(&tmp, text)?;
    std::fs::rename(tmp, path)
}

/// `I_1` (eq. 22) of the aircraft in the attenuated sun, W (0 at night).
pub fn i1_w(ac: &AircraftFile, sun: &Sun, attenuation: f64) -> f64 {
    if sun.dir_enu[2] <= 0.0 {
        return 0.0;
    }
    ac.solar
        .i1_w(sun.irradiance_w_m2 * attenuation.max(0.0), ac.wing_area_m2)
}

/// The cycle problem for a request (wind-aligned frame: the sun is rotated by the wind's
/// FROM direction inside [`problem_with_sun`]).
pub fn problem(req: &PlanRequest) -> CycleProblem {
    let mut ocp = OcpSettings::for_aircraft(&req.aircraft.aircraft());
    ocp.nodes = req.nodes;
    ocp.h_min_m = req.h_clearance_m;
    ocp.control_rate_weight_w = req.control_rate_weight_w;
    ocp.objective = req.objective;
    let mut p = problem_with_sun(
        req.aircraft.aircraft(),
        req.wind,
        &req.sun,
        req.attenuation,
        ocp,
    );
    if req.air_density_kg_m3.is_finite() && req.air_density_kg_m3 > 0.0 {
        p.model.rho_kg_m3 = req.air_density_kg_m3;
    }
    p
}

/// The DS problem `prob` solved from the no-wind cycle `no_wind` when the DS plan's power
/// `ds_w` is below that cycle's (and time is left before `sqp`'s deadline); the solution when
/// it converged above `ds_w`.
pub fn from_no_wind(
    prob: &CycleProblem,
    sqp: &SqpSettings,
    ds_w: f64,
    no_wind: &CycleSolution,
) -> Option<CycleSolution> {
    if ds_w >= no_wind.avg_net_power_w || sqp.deadline.is_some_and(|d| Instant::now() >= d) {
        return None;
    }
    // Its multipliers belong to the calm problem: the DS solve starts without.
    let mut cycle = no_wind.clone();
    cycle.multipliers = Default::default();
    let seed = [Seed {
        label: "no-wind cycle".into(),
        cycle,
    }];
    let d = solve_with_starts(prob, sqp, &StartStrategy::seeds_only(), &seed).ok()?;
    (d.converged && d.avg_net_power_w > ds_w).then_some(d)
}

fn to_plan(sol: &CycleSolution, req: &PlanRequest, prob: &CycleProblem) -> Plan {
    Plan {
        tf_s: sol.tf_s,
        t_s: sol.t_s.clone(),
        states: sol.states.clone(),
        controls: sol.controls.clone(),
        energy: sol.energy,
        avg_net_power_w: sol.avg_net_power_w,
        no_wind_power_w: None,
        turn_sign: sol.turn_sign,
        wind: req.wind,
        i1_w: prob.i1_w,
        soc: req.soc,
        solve_ms: sol.solve_ms,
        iterations: sol.iterations,
    }
}

/// Solve (blocking) with the shipped atlas ([`crate::optim::atlas::builtin_for`]); see
/// [`solve_with_atlas`].
pub fn solve(req: PlanRequest) -> PlanOutcome {
    let prob = problem(&req);
    let atlas = crate::optim::atlas::builtin_for(&prob);
    solve_with_atlas(req, atlas)
}

/// Atlas entries a cold plan (the first, or a full search) starts from, besides their blend:
/// the nearest few are each a different basin, and a plan that misses the best one flies a
/// poorer cycle for as long as it is kept.
pub const COLD_ATLAS_SEEDS: usize = 5;

/// Solve (blocking): the DS cycle, and, when asked, the no-wind comparison with the time
/// left. Only converged solutions count.
///
/// A re-plan (a warm start given) starts from the plan being flown AND from the atlas entry
/// nearest to the new conditions, in parallel, and keeps the better; when neither converges,
/// the cold multistart follows within the same deadline. A first plan, and a re-plan with
/// [`PlanRequest::full_search`], runs the cold multistart with the atlas's
/// [`COLD_ATLAS_SEEDS`] nearest entries and their blend
/// (and the warm start, when there is one) among its starts: warm starts follow their own
/// basin, which a change of conditions can turn into a poor one. An atlas that does not
/// serve the problem (another aircraft or `M`) contributes nothing. When the no-wind
/// comparison ends above the DS plan, the DS problem is solved once more from the no-wind
/// cycle ([`from_no_wind`]) and the better plan kept.
pub fn solve_with_atlas(req: PlanRequest, atlas: Option<&Atlas>) -> PlanOutcome {
    let t0 = Instant::now();
    let prob = problem(&req);
    let sqp = SqpSettings {
        max_iter: req.max_iter,
        deadline: Some(req.deadline),
        ..SqpSettings::default()
    };
    // The nearest entries, and for the cold solves more of them and a blend of the entries
    // around the conditions ([`Atlas::starts`]).
    let near = |k: usize| atlas.map(|a| a.nearest(&prob, k)).unwrap_or_default();
    let around = |k: usize| atlas.map(|a| a.starts(&prob, k)).unwrap_or_default();
    let cold = StartStrategy::cold(prob.ocp.nodes);
    let flown = |w: &Warm| Seed {
        label: "flown plan".into(),
        cycle: w.0.clone(),
    };
    let res = match req.warm.as_ref() {
        Some(w) if req.full_search => {
            let mut seeds = vec![flown(w)];
            seeds.extend(around(COLD_ATLAS_SEEDS));
            solve_with_starts(&prob, &sqp, &cold, &seeds)
        }
        Some(w) => {
            let mut seeds = vec![flown(w)];
            seeds.extend(near(1));
            let r = solve_with_starts(&prob, &sqp, &StartStrategy::seeds_only(), &seeds);
            if !matches!(&r, Ok(s) if s.converged) && Instant::now() < req.deadline {
                solve_with_starts(&prob, &sqp, &cold, &around(COLD_ATLAS_SEEDS))
            } else {
                r
            }
        }
        None => solve_with_starts(&prob, &sqp, &cold, &around(COLD_ATLAS_SEEDS)),
    };
    let mut message = String::new();
    let (mut plan, mut warm_out) = match res {
        Ok(sol) if sol.converged => (Some(to_plan(&sol, &req, &prob)), Some(Warm(sol))),
        Ok(sol) => {
            message = format!("solver {}", sol.status.as_str());
            (None, None)
        }
        Err(e) => {
            message = format!("solver error: {e}");
            (None, None)
        }
    };
    let mut no_wind_power_w = None;
    let mut warm_no_wind = None;
    if req.with_no_wind && plan.is_some() {
        let nw = prob.without_wind();
        // The comparison gets a budget as long as the DS solve had.
        let budget = req.deadline.saturating_duration_since(t0);
        let sqp_nw = SqpSettings {
            deadline: Some(Instant::now() + budget),
            ..sqp.clone()
        };
        let w = req.warm_no_wind.as_ref().map(|w| &w.0);
        let mut r = solve_cycle(&nw, &sqp_nw, w);
        if w.is_some() && !matches!(&r, Ok(s) if s.converged) {
            r = solve_cycle(&nw, &sqp_nw, None);
        }
        match r {
            Ok(s) if s.converged => {
                no_wind_power_w = Some(s.avg_net_power_w);
                // A DS plan below the no-wind cycle is a poor local optimum where the wind
                // can only help: the no-wind cycle starts the DS problem once more (one warm
                // solve, within the comparison's budget).
                let ds_w = plan.as_ref().map(|p: &Plan| p.avg_net_power_w);
                if let Some(d) = ds_w.and_then(|w| from_no_wind(&prob, &sqp_nw, w, &s)) {
                    plan = Some(to_plan(&d, &req, &prob));
                    warm_out = Some(Warm(d));
                }
                warm_no_wind = Some(Warm(s));
            }
            Ok(s) => message = format!("no-wind comparison {}", s.status.as_str()),
            Err(e) => message = format!("no-wind comparison: {e}"),
        }
    }
    PlanOutcome {
        plan,
        no_wind_power_w,
        message,
        solve_ms: t0.elapsed().as_secs_f64() * 1e3,
        warm: warm_out,
        warm_no_wind,
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used)]
    use super::*;
    use crate::physics::wind::{WindField, WindProfile};

    fn request(deadline_s: f64) -> PlanRequest {
        let ac = crate::config::aircraft::load_or_default(None).unwrap();
        let t = crate::physics::ephemeris::parse_utc_iso8601("2026-06-30T18:03:30Z").unwrap();
        let sp = crate::physics::ephemeris::sun_position(45.0, 0.0, t).unwrap();
        PlanRequest {
            aircraft: ac,
            wind: WindField::new(WindProfile::PAPER),
            sun: Sun::from_ephemeris(&sp),
            attenuation: 1.0,
            h_clearance_m: 2.5,
            air_density_kg_m3: crate::physics::constants::RHO_SEA_LEVEL_KG_M3,
            nodes: 30,
            control_rate_weight_w: 10.0,
            objective: Objective::AvgPower,
            max_iter: 200,
            deadline: Instant::now() + std::time::Duration::from_secs_f64(deadline_s),
            with_no_wind: true,
            soc: 0.8,
            warm: None,
            warm_no_wind: None,
            full_search: false,
        }
    }

    #[test]
    fn a_solve_cut_by_its_deadline_never_becomes_a_plan() {
        let out = solve(request(0.05));
        // Either it converged within 50 ms (then the plan is valid) or there is no plan.
        match &out.plan {
            Some(p) => assert!(p.is_valid()),
            None => assert!(!out.message.is_empty() && out.warm.is_none(), "{out:?}"),
        }
    }

    #[test]
    fn a_corrupt_or_mismatched_atlas_is_refused_by_name_and_the_plan_comes_from_the_cold_start() {
        let dir = std::env::temp_dir().join(format!("dynsoar-atlas-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let ac = crate::config::aircraft::load_or_default(None)
            .unwrap()
            .aircraft();
        // Corrupt: not JSON.
        let bad = dir.join("corrupt_atlas.json");
        std::fs::write(&bad, "{ not an atlas").unwrap();
        let e = Atlas::load(&bad, &ac, 30).unwrap_err().to_string();
        assert!(e.contains("corrupt_atlas.json"), "{e}");
        // Mismatched: built for a heavier aircraft, and for another M.
        let mut other = ac;
        other.mass_kg *= 1.5;
        let heavy = dir.join("heavy_atlas.json");
        Atlas::new(&other, 30, Default::default())
            .save(&heavy)
            .unwrap();
        let e = Atlas::load(&heavy, &ac, 30).unwrap_err().to_string();
        assert!(
            e.contains("heavy_atlas.json") && e.contains("aircraft"),
            "{e}"
        );
        let m60 = dir.join("m60_atlas.json");
        Atlas::new(&ac, 60, Default::default()).save(&m60).unwrap();
        let e = Atlas::load(&m60, &ac, 30).unwrap_err().to_string();
        assert!(e.contains("m60_atlas.json") && e.contains("M = 60"), "{e}");
        // The caller goes on without it: the cold multistart plans.
        let out = solve_with_atlas(request(60.0), None);
        assert!(out.plan.as_ref().is_some_and(|p| p.is_valid()), "{out:?}");
        // A mismatched atlas handed in anyway contributes no start.
        let mut wrong = Atlas::new(&other, 30, Default::default());
        let p = problem(&request(1.0));
        let sol = solve_cycle(&p, &SqpSettings::default(), None).unwrap();
        wrong
            .entries
            .push(crate::optim::atlas::Entry::from_solution(
                crate::optim::atlas::Key::of(&p),
                &sol,
            ));
        assert!(wrong.nearest(&p, 3).is_empty());
        std::fs::remove_dir_all(&dir).ok();
    }

    #[test]
    fn a_full_search_re_plan_runs_the_circles_beside_the_warm_start_and_is_not_worse() {
        let mut first = request(60.0);
        first.with_no_wind = false;
        let out = solve(first);
        let warm = out.warm.expect("the first plan converged");
        let mut fast = request(60.0);
        fast.with_no_wind = false;
        fast.warm = Some(warm.clone());
        let fast = solve(fast).warm.expect("the warm re-plan converged");
        let mut full = request(60.0);
        full.with_no_wind = false;
        full.warm = Some(warm);
        full.full_search = true;
        let full = solve(full).warm.expect("the full search converged");
        let labels = |w: &Warm| {
            w.0.starts
                .iter()
                .map(|s| s.label.clone())
                .collect::<Vec<_>>()
        };
        // The fast re-plan starts from the flown plan and the atlas only; the full search
        // also from the circles of the cold multistart.
        assert!(
            labels(&fast).iter().all(|l| !l.ends_with("refined")),
            "{:?}",
            labels(&fast)
        );
        let fl = labels(&full);
        assert!(fl.iter().any(|l| l == "flown plan"), "{fl:?}");
        assert!(fl.iter().any(|l| l.ends_with("refined")), "{fl:?}");
        assert!(
            full.0.avg_net_power_w >= fast.0.avg_net_power_w - 0.05,
            "{} {}",
            full.0.avg_net_power_w,
            fast.0.avg_net_power_w
        );
    }

    #[test]
    fn a_ds_plan_below_the_no_wind_cycle_is_solved_again_from_it() {
        let p = problem(&request(1.0));
        let sqp = SqpSettings::default();
        let nw = solve_cycle(&p.without_wind(), &sqp, None).unwrap();
        assert!(nw.converged);
        // A plan 20 W below the no-wind cycle: the DS solve from that cycle beats both (the
        // paper's dusk wind pays).
        let d = from_no_wind(&p, &sqp, nw.avg_net_power_w - 20.0, &nw).unwrap();
        assert!(
            d.converged && d.avg_net_power_w > nw.avg_net_power_w,
            "{}",
            d.avg_net_power_w
        );
        // A plan already above it is left alone, and so is one out of time.
        assert!(from_no_wind(&p, &sqp, nw.avg_net_power_w + 0.1, &nw).is_none());
        let late = SqpSettings {
            deadline: Some(Instant::now()),
            ..SqpSettings::default()
        };
        assert!(from_no_wind(&p, &late, nw.avg_net_power_w - 20.0, &nw).is_none());
    }

    #[test]
    fn the_problem_is_the_wind_frame_cycle_of_the_request() {
        let req = request(1.0);
        let p = problem(&req);
        assert_eq!(p.ocp.nodes, 30);
        assert_eq!(p.ocp.h_min_m, 2.5);
        assert!((p.i1_w - i1_w(&req.aircraft, &req.sun, 1.0)).abs() < 1e-9);
        // Wind from the north: the paper frame's y axis is east.
        let d = req.sun.dir_wind_frame(0.0);
        assert!((p.sun_dir[1] - d[1]).abs() < 1e-12);
    }
}
