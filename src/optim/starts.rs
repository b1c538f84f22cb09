//! The start strategy of the cycle optimiser: one list of candidate starts, solved and ranked
//! in one place.
//!
//! The cycle problem is multimodal (the cycle time `t_f`, the turn sense and the height
//! band select different local optima, some tens of watts apart). A solve therefore runs a
//! list of [`Candidate`]s:
//!
//! 1. **cycles** handed in by the caller ([`Seed`]): the plan being flown (a re-plan), the
//!    neighbouring time of a day sweep, or atlas entries for nearby conditions
//!    ([`super::atlas`]). Each is resampled onto the problem's node count and solved at full
//!    resolution (with its multipliers when the node count and the turn sense match);
//! 2. **default circles** ([`circles`]): the two shapes of [`guess::default_starts`] (tilted,
//!    wide) and banked circles whose `t_f` spans the problem's `t_f` range from short to
//!    long, in both senses, and a flat circle high in the layer (close to the no-wind
//!    loiter, the floor dynamic soaring must beat). With [`StartStrategy::screen_nodes`] below the problem's `M`
//!    they are first solved on that coarse grid, and only the [`StartStrategy::refine`] best
//!    (at most one per sense and `t_f` band) are refined at full `M` from their coarse cycle;
//! 3. **continuation**, only while nothing has converged: the first circle solved at half
//!    the wind speed (a weaker gradient is easier) and from a raised clearance
//!    (`3 max(h_min, 0.5 m)`: the near-ground shear is the hardest part), each then lowered
//!    to the problem itself; finally the remaining iterations from the best nearly feasible
//!    point.
//!
//! Ranking ([`pick_best`]): converged solutions by objective, then nearly feasible ones by
//! objective, then the least infeasible. With `SqpSettings::multistart == false` the
//! candidates are tried one at a time in order, stopping at the first that converges (the
//! single-start mode of the robustness grid).

use super::guess::{self, Start};
use super::transcription::Transcription;
use super::{finish, sqp, CycleProblem, CycleSolution, OptimError, SqpSettings, StartReport};
use std::f64::consts::TAU;
use std::time::Instant;

/// A cycle to start from.
#[derive(Clone, Debug)]
pub struct Seed {
    /// Name shown in the reports (`flown`, `neighbour`, `atlas ...`).
    pub label: String,
    /// The cycle (any node count).
    pub cycle: CycleSolution,
}

/// What a candidate starts from.
#[derive(Clone, Debug)]
pub enum CandidateKind {
    /// A previous or stored cycle.
    Cycle(Box<CycleSolution>),
    /// A banked circle.
    Circle(Start),
}

/// One candidate start.
#[derive(Clone, Debug)]
pub struct Candidate {
    /// Name shown in the reports.
    pub label: String,
    /// Where it starts.
    pub kind: CandidateKind,
}

/// How [`solve_with_starts`] builds and solves its candidates.
#[derive(Clone, Debug)]
pub struct StartStrategy {
    /// Add the default circles to the caller's cycles.
    pub circles: bool,
    /// Add the `t_f`-diverse circles (only with `circles` and the multistart).
    pub tf_diverse: bool,
    /// Node count of the screening solves of the circles (`0`, or not below the problem's
    /// `M`: every circle is solved at full resolution).
    pub screen_nodes: usize,
    /// How many screened circles are refined at full resolution.
    pub refine: usize,
    /// Run the continuation fallbacks when nothing converged.
    pub continuation: bool,
}

impl StartStrategy {
    /// The cold multistart: circles of every `t_f` band in both senses, screened on a coarse
    /// grid of `clamp(M / 3, 16, 30)` nodes, the three best refined.
    pub fn cold(nodes: usize) -> Self {
        StartStrategy {
            circles: true,
            tf_diverse: true,
            screen_nodes: (nodes / 3).clamp(16, 30),
            refine: 3,
            continuation: true,
        }
    }

    /// Only the caller's cycles (a fast re-plan), the continuation kept for robustness.
    pub fn seeds_only() -> Self {
        StartStrategy {
            circles: false,
            tf_diverse: false,
            screen_nodes: 0,
            refine: 0,
            continuation: false,
        }
    }
}

/// The default circles: [`guess::default_starts`] (the first is the single-start default),
/// then, when `tf_diverse`, circles whose `t_f = 2 pi V / (g tan(bank))` runs geometrically
/// over the problem's `t_f` range (short to long), each tilted by the wind, in both senses.
pub fn circles(problem: &CycleProblem, multistart: bool, tf_diverse: bool) -> Vec<Start> {
    // Tilted +, wide +, tilted -, wide -: the first is the single-start default.
    let mut out = guess::default_starts(problem, true);
    if !(multistart && tf_diverse) {
        return out;
    }
    let o = &problem.ocp;
    let a = &problem.model.aircraft;
    let g = problem.model.g_mps2;
    let Some(base) = out.first().cloned() else {
        return out;
    };
    let v0 = base.v_mps;
    let lo = o.tf_min_s.max(5.0).min(o.tf_max_s);
    let hi = (0.9 * o.tf_max_s).max(lo);
    let n = 4;
    let vw = problem.model.wind.profile.v_ref_mps();
    // A flat circle high in the layer, where the shear is weak: close to the no-wind loiter,
    // the floor of what dynamic soaring must beat.
    let h_high = (0.4 * o.h_max_m).max(o.h_min_m + 2.0 * a.wing_span_m + base.h_mid_m);
    for s in [1.0, -1.0] {
        out.push(Start {
            label: format!("high {}", if s > 0.0 { "+" } else { "-" }),
            turn_sign: s,
            h_mid_m: h_high,
            tilt_m: 0.0,
            ..base.clone()
        });
    }
    for i in 0..n {
        let tf = lo * (hi / lo).powf(i as f64 / (n - 1) as f64);
        let bank = (TAU * v0 / (g * tf))
            .atan()
            .clamp(6f64.to_radians(), 0.85 * a.bank_max_rad);
        let h_low = o.h_min_m + 0.5 * a.wing_span_m * bank.sin() + 1.0;
        // A longer cycle has room for a larger height swing.
        let tilt = (0.6 * vw * v0 / g * (tf / 10.0).sqrt()).clamp(1.0, 30.0);
        for s in [1.0, -1.0] {
            out.push(Start {
                label: format!("tf {:.0} s {}", tf, if s > 0.0 { "+" } else { "-" }),
                turn_sign: s,
                v_mps: v0,
                bank_rad: bank,
                h_mid_m: h_low + tilt,
                tilt_m: tilt,
            });
        }
    }
    out
}

/// The candidate list: the caller's cycles first, then the circles.
pub fn candidates(
    problem: &CycleProblem,
    sqp: &SqpSettings,
    strategy: &StartStrategy,
    seeds: &[Seed],
) -> Vec<Candidate> {
    let mut out: Vec<Candidate> = seeds
        .iter()
        .map(|s| Candidate {
            label: s.label.clone(),
            kind: CandidateKind::Cycle(Box::new(s.cycle.clone())),
        })
        .collect();
    if strategy.circles || out.is_empty() {
        out.extend(
            circles(problem, sqp.multistart, strategy.tf_diverse)
                .into_iter()
                .map(|s| Candidate {
                    label: s.label.clone(),
                    kind: CandidateKind::Circle(s),
                }),
        );
    }
    out
}

fn past(deadline: Option<Instant>) -> bool {
    deadline.is_some_and(|d| Instant::now() >= d)
}

/// Solve `problem` from a cycle (resampled; its multipliers when the node count and sense
/// match).
fn from_cycle(
    problem: &CycleProblem,
    sqp: &SqpSettings,
    w: &CycleSolution,
    label: &str,
) -> Result<CycleSolution, OptimError> {
    if w.states.len() != w.controls.len() + 1 || w.controls.is_empty() {
        return Err(OptimError::Dimension(
            "a start cycle needs M controls and M + 1 states".into(),
        ));
    }
    let ts = Instant::now();
    let s = if w.turn_sign < 0.0 { -1.0 } else { 1.0 };
    let tr = Transcription::new(problem, s);
    let z0 = guess::resample(&tr, w)?;
    let m = &w.multipliers;
    let mult = (w.controls.len() == problem.ocp.nodes
        && w.turn_sign == s
        && !m.eq.is_empty()
        && m.eq.len() == tr.n_eq())
    .then_some(m);
    let r = sqp::solve(&tr, z0, mult, sqp)?;
    let mut sol = finish(&tr, &r, label);
    sol.solve_ms = ts.elapsed().as_secs_f64() * 1e3;
    Ok(sol)
}

/// Solve `problem` from a circle.
fn from_circle(
    problem: &CycleProblem,
    sqp: &SqpSettings,
    st: &Start,
) -> Result<CycleSolution, OptimError> {
    let ts = Instant::now();
    let tr = Transcription::new(problem, st.turn_sign);
    let z0 = guess::circle(&tr, st);
    let r = sqp::solve(&tr, z0, None, sqp)?;
    let mut sol = finish(&tr, &r, &st.label);
    sol.solve_ms = ts.elapsed().as_secs_f64() * 1e3;
    Ok(sol)
}

fn solve_one(
    problem: &CycleProblem,
    sqp: &SqpSettings,
    c: &Candidate,
) -> Result<CycleSolution, OptimError> {
    match &c.kind {
        CandidateKind::Cycle(w) => from_cycle(problem, sqp, w, &c.label),
        CandidateKind::Circle(st) => from_circle(problem, sqp, st),
    }
}

/// The multistart's own pool of `threads` workers (0: rayon's default).
fn pool(threads: usize) -> Result<rayon::ThreadPool, OptimError> {
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .map_err(|e| OptimError::BadSettings(format!("thread pool: {e}")))
}

fn par_map<T: Sync, R: Send>(
    threads: usize,
    items: &[T],
    f: impl Fn(&T) -> R + Sync + Send,
) -> Result<Vec<R>, OptimError> {
    if items.len() <= 1 || threads == 1 {
        return Ok(map_in(false, items, f));
    }
    Ok(pool(threads)?.install(|| map_in(true, items, f)))
}

/// `f` over `items`, in parallel on the current rayon pool when `par`.
fn map_in<T: Sync, R: Send>(par: bool, items: &[T], f: impl Fn(&T) -> R + Sync + Send) -> Vec<R> {
    use rayon::prelude::*;
    if par && items.len() > 1 {
        items.par_iter().map(f).collect()
    } else {
        items.iter().map(f).collect()
    }
}

/// Ranking key: converged by objective, then nearly feasible by objective, then the least
/// infeasible.
fn rank_key(s: &CycleSolution) -> (u8, f64) {
    let obj = s.avg_net_power_w;
    if !obj.is_finite() {
        (3, 0.0)
    } else if s.converged {
        (0, -obj)
    } else if s.feas_residual < 1e-4 {
        (1, -obj)
    } else {
        (2, s.feas_residual)
    }
}

/// Best of several solutions (see [`rank_key`]).
pub fn pick_best(sols: Vec<CycleSolution>) -> Option<CycleSolution> {
    sols.into_iter().min_by(|a, b| {
        let (ka, kb) = (rank_key(a), rank_key(b));
        ka.0.cmp(&kb.0).then(ka.1.total_cmp(&kb.1))
    })
}

/// The screened circles to refine: the best `k` by [`rank_key`], at most one per turn sense
/// and `t_f` band (bands a factor 1.5 apart), then the best remaining ones up to `k`.
fn pick_distinct(mut sols: Vec<(usize, CycleSolution)>, k: usize) -> Vec<(usize, CycleSolution)> {
    sols.sort_by(|a, b| {
        let (ka, kb) = (rank_key(&a.1), rank_key(&b.1));
        ka.0.cmp(&kb.0).then(ka.1.total_cmp(&kb.1))
    });
    let mut keep: Vec<(usize, CycleSolution)> = Vec::new();
    let mut rest = Vec::new();
    for (i, s) in sols {
        let band = |x: &CycleSolution| (x.tf_s.max(1e-3).ln() / 1.5f64.ln()).round() as i64;
        let dup = keep
            .iter()
            .any(|(_, q)| q.turn_sign == s.turn_sign && band(q) == band(&s));
        if keep.len() < k && !dup && rank_key(&s).0 <= 1 {
            keep.push((i, s));
        } else {
            rest.push((i, s));
        }
    }
    for r in rest {
        if keep.len() >= k {
            break;
        }
        keep.push(r);
    }
    keep
}

/// Solve `problem` by the start strategy: the caller's `seeds` and, as `strategy` asks, the
/// default circles (see the module doc). Returns the best solution with one
/// [`StartReport`] per solve in [`CycleSolution::starts`].
pub fn solve_with_starts(
    problem: &CycleProblem,
    sqp: &SqpSettings,
    strategy: &StartStrategy,
    seeds: &[Seed],
) -> Result<CycleSolution, OptimError> {
    problem.validate()?;
    sqp.validate()?;
    let t0 = Instant::now();
    let cands = candidates(problem, sqp, strategy, seeds);
    let mut sols: Vec<CycleSolution> = Vec::new();
    if !sqp.multistart {
        // One at a time, until one converges.
        for c in &cands {
            if sols.iter().any(|s| s.converged) || (past(sqp.deadline) && !sols.is_empty()) {
                break;
            }
            sols.push(solve_one(problem, sqp, c)?);
        }
    } else {
        let (cycles, circles): (Vec<&Candidate>, Vec<&Candidate>) = cands
            .iter()
            .partition(|c| matches!(c.kind, CandidateKind::Cycle(_)));
        let screen = strategy.screen_nodes;
        let coarse = screen >= 8 && screen < problem.ocp.nodes && circles.len() > strategy.refine;
        if coarse {
            // Two branches side by side: the cycles at full M, and the circles on the coarse
            // grid followed by the refinement of the chosen ones at full M. Idle threads of
            // one branch take work from the other, so neither a long cycle solve nor the
            // refinements run alone.
            let mut small = problem.clone();
            small.ocp.nodes = screen;
            let refine = strategy.refine.max(1);
            let circles_branch = |par: bool| -> Result<Vec<CycleSolution>, OptimError> {
                let res = map_in(par, &circles, |c| solve_one(&small, sqp, c));
                let mut screened = Vec::with_capacity(res.len());
                for (i, r) in res.into_iter().enumerate() {
                    screened.push((i, r?));
                }
                let chosen = pick_distinct(screened, refine);
                map_in(par, &chosen, |(i, s)| {
                    let label = format!("{} refined", circles[*i].label);
                    let mut r = from_cycle(problem, sqp, s, &label)?;
                    r.iterations += s.iterations;
                    Ok(r)
                })
                .into_iter()
                .collect()
            };
            let cycles_branch = |par: bool| map_in(par, &cycles, |c| solve_one(problem, sqp, c));
            let (from_cycles, from_circles) = if sqp.threads == 1 {
                (cycles_branch(false), circles_branch(false))
            } else {
                pool(sqp.threads)?
                    .install(|| rayon::join(|| cycles_branch(true), || circles_branch(true)))
            };
            for r in from_cycles {
                sols.push(r?);
            }
            sols.extend(from_circles?);
        } else {
            let res = par_map(sqp.threads, &cands, |c| solve_one(problem, sqp, c))?;
            for r in res {
                sols.push(r?);
            }
        }
    }
    if strategy.continuation || seeds.is_empty() {
        continuation(problem, sqp, &mut sols)?;
    }
    let reports: Vec<StartReport> = sols.iter().flat_map(|s| s.starts.clone()).collect();
    let mut best = pick_best(sols).ok_or_else(|| OptimError::BadSettings("no start".into()))?;
    best.starts = reports;
    best.solve_ms = t0.elapsed().as_secs_f64() * 1e3;
    Ok(best)
}

/// The continuation fallbacks of the module doc, each only while nothing has converged.
fn continuation(
    problem: &CycleProblem,
    sqp: &SqpSettings,
    sols: &mut Vec<CycleSolution>,
) -> Result<(), OptimError> {
    let none = |sols: &Vec<CycleSolution>| !sols.iter().any(|s| s.converged) && !past(sqp.deadline);
    let Some(first) = guess::default_starts(problem, false).into_iter().next() else {
        return Ok(());
    };
    // Solve an easier variant from the first circle, then the problem itself from that cycle
    // when the variant's point is close enough to feasible.
    let continued = |easier: &CycleProblem, label: &str, max_feas: f64| {
        let es = from_circle(easier, sqp, &first)?;
        if past(sqp.deadline) || es.feas_residual >= max_feas {
            return Ok(None);
        }
        let label = format!("{} via {label}", first.label);
        from_cycle(problem, sqp, &es, &label).map(Some)
    };
    if none(sols) {
        sols.extend(continued(
            &problem.with_wind_scaled(0.5),
            "half wind",
            f64::INFINITY,
        )?);
    }
    if none(sols) {
        let high = problem.with_h_min(problem.ocp.h_min_m.max(0.5) * 3.0);
        sols.extend(continued(&high, "raised floor", 1e-3)?);
    }
    if none(sols) {
        if let Some(b) = sols
            .iter()
            .filter(|s| s.feas_residual < 1e-3)
            .max_by(|a, b| a.avg_net_power_w.total_cmp(&b.avg_net_power_w))
            .cloned()
        {
            let tr = Transcription::new(problem, b.turn_sign);
            if let Some(z0) = tr.pack(&b) {
                let r = sqp::solve(&tr, z0, Some(&b.multipliers), sqp)?;
                let label = b
                    .starts
                    .first()
                    .map(|r| r.label.clone())
                    .unwrap_or_default();
                let mut c = finish(&tr, &r, &format!("{label} continued"));
                c.iterations += b.iterations;
                sols.push(c);
            }
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used)]
    use super::*;
    use crate::optim::{problem_with_sun, OcpSettings};
    use crate::physics::dynamics::Aircraft;
    use crate::physics::sun::paper_sun;
    use crate::physics::wind::{WindField, WindProfile};

    fn paper() -> CycleProblem {
        let ac = Aircraft::paper();
        let ocp = OcpSettings::for_aircraft(&ac);
        problem_with_sun(
            ac,
            WindField::new(WindProfile::PAPER),
            &paper_sun(45.0, 180.0, 18.0),
            1.0,
            ocp,
        )
    }

    #[test]
    fn the_circles_span_the_tf_range_in_both_senses() {
        let p = paper();
        let c = circles(&p, true, true);
        let tf = |s: &Start| {
            let v = s.v_mps;
            TAU * v / (p.model.g_mps2 * s.bank_rad.tan())
        };
        let (lo, hi) = c
            .iter()
            .map(tf)
            .fold((f64::INFINITY, 0.0f64), |(a, b), t| (a.min(t), b.max(t)));
        assert!(lo < 8.0 && hi > 25.0, "t_f seeds {lo:.1}..{hi:.1} s");
        assert!(c.iter().any(|s| s.turn_sign > 0.0) && c.iter().any(|s| s.turn_sign < 0.0));
        // Single-start mode: the default start first.
        let one = circles(&p, false, true);
        assert_eq!(one[0].turn_sign, 1.0);
        assert!(one[0].tilt_m > 0.0);
    }

    #[test]
    fn distinct_refinement_keeps_one_per_sense_and_band() {
        let p = paper();
        let mut s = crate::optim::solve_cycle(
            &p.with_wind_scaled(1.0),
            &SqpSettings {
                multistart: false,
                threads: 1,
                max_iter: 3,
                ..SqpSettings::default()
            },
            None,
        )
        .unwrap();
        s.converged = true;
        s.feas_residual = 0.0;
        let mut a = s.clone();
        a.avg_net_power_w = 10.0;
        let mut b = s.clone();
        b.avg_net_power_w = 9.0;
        let mut c = s.clone();
        c.avg_net_power_w = 8.0;
        c.tf_s = s.tf_s * 3.0;
        let keep = pick_distinct(vec![(0, a), (1, b), (2, c)], 2);
        let idx: Vec<usize> = keep.iter().map(|k| k.0).collect();
        assert_eq!(idx, vec![0, 2]);
    }
}
