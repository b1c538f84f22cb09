//! Mission energy analysis (paper sections 3.3 and 4.3-4.5): attitude maps (eqs. 20-28), the
//! day sweep of optimal cycles (Figs. 17-18), the multi-day battery history (Fig. 19), the
//! minimum solar-power-system mass (eqs. 16-19, Table 3, Fig. 20) and the study of Tables 3-6.
//!
//! | module | what |
//! |---|---|
//! | [`attitude`] | eq. 28 maps with the best bank of eq. 25, maxima, sweeps (Figs. 6-12) |
//! | [`budget`] | `P_sp(t)` tables, battery integration, `E_charge`, eqs. 16-19 |
//! | [`cycle`] | what a mission keeps of one optimised cycle; the [`cycle::CycleSolver`] seam |
//! | [`adapter`] | [`cycle::CycleSolver`] over [`crate::optim::solve_cycle`] |
//! | [`sweep`] | the day sweep, warm-started from the neighbouring time |
//! | [`study`] | Tables 3-6: the cases, the paper's numbers, the parallel run |
//! | [`ident`] | aircraft identification from a flight log (drag polar, lift curve, thrust) |
//! | [`robust`] | the robustness grid of single-start solves over conditions |
//! | `flags` | the optimiser flags every mission command takes (feature `cli`) |
//! | `plot` | PNG figures (feature `cli`; the drawing, with plotters, needs feature `plot`) |

pub mod adapter;
pub mod attitude;
pub mod budget;
pub mod cycle;
#[cfg(feature = "cli")]
pub mod flags;
pub mod ident;
#[cfg(feature = "cli")]
pub mod plot;
pub mod robust;
pub mod study;
pub mod sweep;

pub use cycle::{CycleSolver, CycleSummary, MissionError, Scenario, SolveSettings};
