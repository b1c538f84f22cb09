//! [`CycleSolver`] over the cycle optimiser. Until `crate::optim::solve_cycle` is on main this
//! reports that the optimiser is unavailable.

use crate::mission::cycle::{CycleConditions, CycleSolver, CycleSummary, MissionError, Scenario};

/// The optimiser behind the mission commands.
#[derive(Debug, Clone)]
pub struct OptimSolver {
    _scenario: Scenario,
}

impl OptimSolver {
    /// A solver for `scenario`.
    pub fn new(scenario: &Scenario) -> Result<Self, MissionError> {
        Ok(OptimSolver {
            _scenario: scenario.clone(),
        })
    }
}

impl CycleSolver for OptimSolver {
    type Warm = ();
    fn solve(
        &self,
        _when: &CycleConditions,
        _warm: Option<&()>,
    ) -> Result<(CycleSummary, ()), MissionError> {
        Err(MissionError::Optimiser(
            "the cycle optimiser (dynsoar::optim::solve_cycle) is not built yet".into(),
        ))
    }
}
