//! [`CycleSolver`] over the cycle optimiser [`crate::optim::solve_cycle`]: the scenario's
//! aircraft and wind, the sun of each time of day, the mission's optimiser settings; the
//! no-DS variant is [`crate::optim::CycleProblem::without_wind`] (same aircraft, same sun).

use crate::mission::cycle::{
    CycleConditions, CycleSolver, CycleSummary, MissionError, Scenario, TrajPoint,
};
use crate::optim::atlas::Key;
use crate::optim::starts::{solve_with_starts, Seed, StartStrategy};
use crate::optim::{
    problem_with_sun, solve_cycle, CycleProblem, CycleSolution, Objective, OcpSettings, OptimError,
    SqpSettings,
};

/// The optimiser behind the mission commands.
#[derive(Debug, Clone)]
pub struct OptimSolver {
    scenario: Scenario,
    ocp: OcpSettings,
    sqp: SqpSettings,
}

impl OptimSolver {
    /// A solver for `scenario`: the optimiser's defaults for the aircraft, overridden by the
    /// scenario's settings.
    pub fn new(scenario: &Scenario) -> Result<Self, MissionError> {
        let ac = scenario.aircraft.aircraft();
        let mut ocp = OcpSettings::for_aircraft(&ac);
        let s = &scenario.solve;
        if let Some(v) = s.h_min_m {
            ocp.h_min_m = v;
        }
        if let Some(v) = s.thrust_max_n {
            ocp.thrust_max_n = v;
        }
        if let Some(v) = s.v_min_mps {
            ocp.v_min_mps = v;
        }
        if let Some(v) = s.tf_min_s {
            ocp.tf_min_s = v;
        }
        if let Some(v) = s.tf_max_s {
            ocp.tf_max_s = v;
        }
        if let Some(v) = s.nodes {
            ocp.nodes = v;
        }
        ocp.free_heading = s.free_heading;
        ocp.objective = s.objective;
        if ocp.tf_min_s > ocp.tf_max_s {
            return Err(MissionError::Invalid(format!(
                "t_f bounds {} > {} s",
                ocp.tf_min_s, ocp.tf_max_s
            )));
        }
        let mut sqp = SqpSettings::default();
        if let Some(n) = s.max_iter {
            sqp.max_iter = n;
        }
        Ok(OptimSolver {
            scenario: scenario.clone(),
            ocp,
            sqp,
        })
    }

    /// The optimiser settings in use.
    pub fn ocp(&self) -> &OcpSettings {
        &self.ocp
    }

    /// One solve of `when`'s problem by `solve`, with the mission's settings and the deadline
    /// of its time limit.
    fn run(
        &self,
        when: &CycleConditions,
        solve: impl FnOnce(&CycleProblem, &SqpSettings) -> Result<CycleSolution, OptimError>,
    ) -> Result<(CycleSummary, CycleSolution), MissionError> {
        let mut sqp = self.sqp.clone();
        if let Some(t) = self.scenario.solve.time_limit_s {
            sqp.deadline = Some(std::time::Instant::now() + std::time::Duration::from_secs_f64(t));
        }
        let sol =
            solve(&self.problem(when), &sqp).map_err(|e| MissionError::Optimiser(e.to_string()))?;
        Ok((summarise(&sol), sol))
    }

    /// The cycle problem for `when`.
    pub fn problem(&self, when: &CycleConditions) -> CycleProblem {
        // The sun of `when` is already attenuated.
        let mut p = problem_with_sun(
            self.scenario.aircraft.aircraft(),
            self.scenario.env.wind_field(),
            &when.sun,
            1.0,
            self.ocp.clone(),
        );
        p.model.rho_kg_m3 = self.scenario.env.air.rho_kg_m3;
        p.model.g_mps2 = self.scenario.env.air.g_mps2;
        if when.with_wind {
            p
        } else {
            p.without_wind()
        }
    }
}

/// What the mission keeps of an optimiser solution.
pub fn summarise(sol: &CycleSolution) -> CycleSummary {
    let trajectory = sol
        .t_s
        .iter()
        .zip(&sol.states)
        .map(|(&t_s, x)| TrajPoint {
            t_s,
            x_m: x.x_m,
            y_m: x.y_m,
            h_m: x.h_m,
            v_mps: x.v_mps,
            psi_deg: x.psi_rad.to_degrees(),
            gamma_deg: x.gamma_rad.to_degrees(),
        })
        .collect();
    CycleSummary {
        status: sol.status.as_str().to_string(),
        converged: sol.converged,
        tf_s: sol.tf_s,
        energy: sol.energy,
        p_thrust_max_w: sol.p_thrust_max_w,
        min_clearance_m: sol.min_clearance_m,
        iterations: sol.iterations,
        solve_ms: sol.solve_ms,
        turn_sign: sol.turn_sign,
        trajectory,
    }
}

impl CycleSolver for OptimSolver {
    type Warm = CycleSolution;

    fn solve(
        &self,
        when: &CycleConditions,
        warm: Option<&CycleSolution>,
    ) -> Result<(CycleSummary, CycleSolution), MissionError> {
        self.run(when, |problem, sqp| solve_cycle(problem, sqp, warm))
    }

    /// The one start `warm` ([`crate::optim::starts::StartStrategy::seeds_only`]).
    fn solve_from(
        &self,
        when: &CycleConditions,
        warm: &CycleSolution,
    ) -> Result<(CycleSummary, CycleSolution), MissionError> {
        let seeds = [Seed {
            label: "neighbour".into(),
            cycle: warm.clone(),
        }];
        self.run(when, |problem, sqp| {
            solve_with_starts(problem, sqp, &StartStrategy::seeds_only(), &seeds)
        })
    }

    /// The map of [`crate::optim::symmetry`] whose image of `from`'s problem is `to`'s (the
    /// atlas key's features within 1e-6 scaled units), applied to `warm`.
    fn image(
        &self,
        warm: &CycleSolution,
        from: &CycleConditions,
        to: &CycleConditions,
    ) -> Option<CycleSolution> {
        let kf = Key::of(&self.problem(from));
        let kt = Key::of(&self.problem(to));
        kf.symmetries_to(&kt)
            .into_iter()
            .filter(|s| !s.is_identity())
            .find(|s| kt.distance(&kf.mapped(s)) < 1e-6)
            .map(|s| s.cycle(warm).0)
    }

    /// Converged first, then the objective the solver maximises (`E_sp` for eq. 32).
    fn better(&self, a: &CycleSummary, b: &CycleSummary) -> bool {
        match (a.converged, b.converged) {
            (true, false) => true,
            (false, true) => false,
            _ => match self.ocp.objective {
                Objective::CycleEnergy => a.energy.sp_j() > b.energy.sp_j(),
                Objective::AvgPower => a.p_sp_w() > b.p_sp_w(),
            },
        }
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used)]
    use super::*;
    use crate::config::{aircraft, environment};
    use crate::mission::cycle::SolveSettings;
    use crate::optim::search::reintegrate;
    use crate::physics::sun::paper_sun;

    fn solver(wind_from_deg: f64) -> OptimSolver {
        let mut env = environment::load_or_default(None).unwrap();
        env.wind.from_deg = wind_from_deg;
        let sc = Scenario {
            aircraft: aircraft::load_or_default(None).unwrap(),
            env,
            solve: SolveSettings {
                nodes: Some(30),
                ..SolveSettings::default()
            },
        };
        OptimSolver::new(&sc).unwrap()
    }

    fn at(t: f64, with_wind: bool) -> CycleConditions {
        CycleConditions {
            solar_time_h: t,
            sun: paper_sun(45.0, 180.0, t),
            with_wind,
        }
    }

    #[test]
    fn the_evening_is_the_mirror_image_of_the_morning_in_a_wind_along_the_meridian() {
        let s = solver(0.0);
        let (morning, evening) = (at(7.0, true), at(17.0, true));
        let (_, cycle) = s.solve(&morning, None).unwrap();
        let img = s.image(&cycle, &morning, &evening).expect("a mirror image");
        assert_eq!(img.turn_sign, -cycle.turn_sign);
        // The image flies the same power in the evening problem.
        let own = reintegrate(&s.problem(&morning), &cycle, 4).avg_net_power_w;
        let mapped = reintegrate(&s.problem(&evening), &img, 4).avg_net_power_w;
        assert!((own - mapped).abs() < 0.5, "{own} W against {mapped} W");
        // Not an image of another hour, and in a wind across the meridian no image at all.
        assert!(s.image(&cycle, &morning, &at(16.0, true)).is_none());
        let across = solver(90.0);
        assert!(across.image(&cycle, &morning, &evening).is_none());
        // Without wind any sun of the same elevation is a turned image.
        let (_, calm) = across.solve(&at(7.0, false), None).unwrap();
        assert!(across
            .image(&calm, &at(7.0, false), &at(17.0, false))
            .is_some());
    }
}
