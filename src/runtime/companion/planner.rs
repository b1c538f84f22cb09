//! The thin adapter between the companion and the optimiser (`dynsoar::optim`): builds the
//! cycle problem for the current conditions, solves it with a wall-clock deadline (called on
//! a blocking worker, never on the MAVLink task), and turns a converged solution into a
//! [`Plan`]. A solution that did not converge never becomes a plan.

use super::plan::Plan;
use crate::config::aircraft::AircraftFile;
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
    /// Collocation nodes.
    pub nodes: usize,
    /// 0 average power, 1 cycle energy.
    pub objective: u8,
    /// SQP iteration limit.
    pub max_iter: usize,
    /// Wall-clock deadline.
    pub deadline: Instant,
    /// Also solve the no-wind comparison.
    pub with_no_wind: bool,
    /// Battery state of charge at request (recorded in the plan).
    pub soc: f64,
    /// Warm start.
    pub warm: Option<Warm>,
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
}

/// The optimiser's own solution kept for warm starts.
#[derive(Debug, Clone)]
pub struct Warm(CycleSolution);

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
    ocp.objective = if req.objective == 1 {
        Objective::CycleEnergy
    } else {
        Objective::AvgPower
    };
    problem_with_sun(&req.aircraft, req.wind, &req.sun, req.attenuation, ocp)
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

/// Solve (blocking): the DS cycle (warm-started when possible, else the multistart), and,
/// when asked, the no-wind comparison with the time left. Only converged solutions count.
pub fn solve(req: PlanRequest) -> PlanOutcome {
    let t0 = Instant::now();
    let prob = problem(&req);
    let sqp = SqpSettings {
        max_iter: req.max_iter,
        deadline: Some(req.deadline),
        ..SqpSettings::default()
    };
    let warm = req.warm.as_ref().map(|w| &w.0);
    let mut res = solve_cycle(&prob, &sqp, warm);
    // A warm start that fails gets one cold multistart within the same deadline.
    if warm.is_some() && !matches!(&res, Ok(s) if s.converged) && Instant::now() < req.deadline {
        res = solve_cycle(&prob, &sqp, None);
    }
    let mut message = String::new();
    let (plan, warm_out) = match res {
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
    if req.with_no_wind && plan.is_some() {
        let nw = prob.without_wind();
        let sqp_nw = SqpSettings {
            deadline: Some(
                req.deadline
                    .max(Instant::now() + std::time::Duration::from_secs(5)),
            ),
            ..sqp.clone()
        };
        match solve_cycle(&nw, &sqp_nw, None) {
            Ok(s) if s.converged => no_wind_power_w = Some(s.avg_net_power_w),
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
            nodes: 30,
            objective: 0,
            max_iter: 200,
            deadline: Instant::now() + std::time::Duration::from_secs_f64(deadline_s),
            with_no_wind: true,
            soc: 0.8,
            warm: None,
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
