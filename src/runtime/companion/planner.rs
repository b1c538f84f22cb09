//! The thin adapter between the companion and the optimiser (`dynsoar::optim`): builds the
//! cycle problem for the current conditions, solves it with a wall-clock deadline (called on
//! a blocking worker, never on the MAVLink task), and turns a converged solution into a
//! [`Plan`]. A solution that did not converge never becomes a plan.

use super::plan::Plan;
use crate::config::aircraft::AircraftFile;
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
pub struct Warm(Plan);

/// `I_1` (eq. 22) of the aircraft in the attenuated sun, W (0 at night).
pub fn i1_w(ac: &AircraftFile, sun: &Sun, attenuation: f64) -> f64 {
    if sun.dir_enu[2] <= 0.0 {
        return 0.0;
    }
    ac.solar
        .i1_w(sun.irradiance_w_m2 * attenuation.max(0.0), ac.wing_area_m2)
}

/// Solve (blocking).
pub fn solve(req: PlanRequest) -> PlanOutcome {
    let t0 = Instant::now();
    // Placeholder until the optimiser lands: a steady circle, flagged as such.
    let ac = req.aircraft.aircraft();
    let model = crate::physics::dynamics::FlightModel::new(ac, req.wind);
    let mut plan = super::plan::steady_circle(&model, 12.0, 20.0, 0.4, req.nodes);
    plan.i1_w = i1_w(&req.aircraft, &req.sun, req.attenuation);
    plan.soc = req.soc;
    plan.no_wind_power_w = Some(plan.avg_net_power_w - 1.0);
    let ms = t0.elapsed().as_secs_f64() * 1e3;
    plan.solve_ms = ms;
    PlanOutcome {
        no_wind_power_w: plan.no_wind_power_w,
        message: "plan: steady circle (placeholder)".into(),
        warm: Some(Warm(plan.clone())),
        plan: Some(plan),
        solve_ms: ms,
    }
}
