//! Robustness of the cycle optimiser from the default initial guess over the robustness grid
//! (time of day, V_R 2-12 m/s, p 0.1-1, h_min 0.5-5 m, both solar readings).
//!
//! The full 200-condition grid is too long for the test budget on 2 cores, so this test runs
//! the first 100 conditions of the same grid at M = 40 in parallel and asserts a 99 %
//! convergence rate: at most one failure. The full-grid rates are measured by
//! `dynsoar bench optimizer --robustness 200` (docs/benchmarks.md).
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use dynsoar::mission::robust;
use rayon::prelude::*;

#[test]
fn robustness_subset_converges_from_the_default_guess() {
    let n = 100;
    let grid = robust::grid(n);
    let res: Vec<robust::Outcome> = grid
        .par_iter()
        .map(|&(h, v, p, hm, i1)| robust::case(h, v, p, hm, i1, 40, 0.0))
        .collect();
    let ok = res.iter().filter(|r| r.converged).count();
    for r in res.iter().filter(|r| !r.converged) {
        println!("not converged: {}", r.line);
    }
    let rate = ok as f64 / n as f64;
    let first = res.iter().filter(|r| r.first_start).count();
    println!(
        "robustness subset: {ok}/{n} = {:.1} % ({first} from the default start alone)",
        100.0 * rate
    );
    // The floor: 99 % converged.
    assert!(ok + 1 >= n, "only {ok}/{n} converged");
}

/// Weak-wind night cycles, where the QP's multipliers meet the KKT test at an infeasible
/// iterate along a flat objective (the case the SQP's feasibility-first rule is for),
/// converge from the default start alone, without a fallback.
#[test]
fn weak_wind_night_cycles_converge_from_the_default_start() {
    for (p, h_min) in [(0.5, 5.0), (0.25, 1.0)] {
        let r = robust::case(0.0, 2.0, p, h_min, false, 100, 0.0);
        assert!(r.first_start, "{} ({:?})", r.line, r.first_status);
    }
}
