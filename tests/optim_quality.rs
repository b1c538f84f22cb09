//! The quality condition set and its committed best-known cycles
//! (`tests/data/quality/best_known.json`, written by `dynsoar quality search`): the cases are
//! posed as the production commands pose them, the data matches the set, its cycles are
//! cycles of their problems (an accurate re-integration reproduces their power and closes
//! every interval), and the best known is not below what a default solve finds.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use dynsoar::config::{aircraft, companion, environment};
use dynsoar::mission::adapter::OptimSolver;
use dynsoar::mission::cycle::CycleConditions;
use dynsoar::mission::{Scenario, SolveSettings};
use dynsoar::optim::quality::*;
use dynsoar::optim::search::{reintegrate, SearchSettings};
use dynsoar::optim::transcription::Transcription;
use dynsoar::optim::{solve_cycle, CycleProblem, SqpSettings};
use dynsoar::physics::sun::paper_sun;
use dynsoar::runtime::companion::planner::{self, PlanRequest};
use std::sync::OnceLock;
use std::time::{Duration, Instant};

fn data() -> &'static BestKnownFile {
    static D: OnceLock<BestKnownFile> = OnceLock::new();
    D.get_or_init(|| {
        let p = concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/tests/data/quality/best_known.json"
        );
        let text = std::fs::read_to_string(p).expect("best_known.json");
        serde_json::from_str(&text).expect("best-known schema")
    })
}

fn settings() -> (aircraft::AircraftFile, CompanionSettings) {
    let ac = aircraft::load_or_default(None).unwrap();
    let comp = companion::load_or_default(None).unwrap().cycle_settings();
    (ac, comp)
}

fn same_problem(a: &CycleProblem, b: &CycleProblem) {
    for i in 0..3 {
        assert!((a.sun_dir[i] - b.sun_dir[i]).abs() < 1e-12, "sun {i}");
    }
    assert!((a.i1_w - b.i1_w).abs() < 1e-9);
    let (o, q) = (&a.ocp, &b.ocp);
    assert_eq!(o.nodes, q.nodes);
    assert_eq!(o.substeps, q.substeps);
    for (x, y) in [
        (o.h_min_m, q.h_min_m),
        (o.tf_min_s, q.tf_min_s),
        (o.tf_max_s, q.tf_max_s),
        (o.thrust_max_n, q.thrust_max_n),
        (o.v_min_mps, q.v_min_mps),
        (o.v_max_mps, q.v_max_mps),
        (o.control_rate_weight_w, q.control_rate_weight_w),
        (a.model.rho_kg_m3, b.model.rho_kg_m3),
        (a.model.g_mps2, b.model.g_mps2),
    ] {
        assert!((x - y).abs() < 1e-12, "{x} vs {y}");
    }
    assert_eq!(o.objective, q.objective);
    assert_eq!(a.model.wind, b.model.wind);
}

#[test]
fn day_180_cases_are_what_the_day_command_solves() {
    let (ac, comp) = settings();
    let mut env = environment::load_or_default(None).unwrap();
    env.site.day = 180.0;
    let sc = Scenario {
        aircraft: ac.clone(),
        env,
        solve: SolveSettings {
            h_min_m: Some(1.0),
            thrust_max_n: Some(30.0),
            v_min_mps: Some(7.7929),
            tf_min_s: Some(4.0),
            tf_max_s: Some(40.0),
            ..SolveSettings::default()
        },
    };
    let solver = OptimSolver::new(&sc).unwrap();
    let site = dynsoar::mission::study::site_of(&sc);
    let day: Vec<Condition> = conditions()
        .into_iter()
        .filter(|c| c.group == "day180")
        .collect();
    assert_eq!(day.len(), 24);
    for c in &day {
        let when = CycleConditions {
            solar_time_h: c.solar_time_h,
            sun: site.sun(c.solar_time_h),
            with_wind: true,
        };
        same_problem(&c.problem(&ac.aircraft(), &comp), &solver.problem(&when));
        let dry = CycleConditions {
            with_wind: false,
            ..when
        };
        same_problem(
            &c.problem(&ac.aircraft(), &comp).without_wind(),
            &solver.problem(&dry),
        );
    }
}

#[test]
fn companion_cases_are_what_the_planner_solves() {
    let (ac, comp) = settings();
    let file = companion::load_or_default(None).unwrap();
    for c in conditions()
        .into_iter()
        .filter(|c| c.settings == SettingsKind::Companion)
        .take(10)
    {
        let req = PlanRequest {
            aircraft: ac.clone(),
            wind: c.wind(),
            sun: paper_sun(c.lat_deg, c.day, c.solar_time_h),
            attenuation: 1.0,
            h_clearance_m: comp.h_clearance_m,
            air_density_kg_m3: dynsoar::physics::constants::RHO_SEA_LEVEL_KG_M3,
            nodes: comp.nodes,
            control_rate_weight_w: comp.control_rate_weight_w,
            objective: file.planner.objective,
            max_iter: file.planner.max_iter,
            deadline: Instant::now() + Duration::from_secs(1),
            with_no_wind: true,
            soc: 1.0,
            warm: None,
            warm_no_wind: None,
            full_search: false,
        };
        same_problem(&c.problem(&ac.aircraft(), &comp), &planner::problem(&req));
    }
}

#[test]
fn the_data_matches_the_set_with_consistent_cycles() {
    let (ac, comp) = settings();
    let d = data();
    assert_eq!(d.format, BEST_KNOWN_FORMAT);
    assert_eq!(d.version, BEST_KNOWN_VERSION);
    assert_eq!(d.companion, comp, "data made for other companion settings");
    let set = conditions();
    assert!(!d.cases.is_empty());
    // Every entry is a case of the set, in the set's order, each at most once.
    let mut last = None;
    let mut with_ds = 0;
    for e in &d.cases {
        let c = &e.condition;
        let i = set
            .iter()
            .position(|s| s.id == c.id)
            .expect("case of the set");
        assert_eq!(&set[i], c, "{} differs from the set", c.id);
        assert!(last.is_none_or(|l| i > l), "{} out of order", c.id);
        last = Some(i);
        let p = c.problem(&ac.aircraft(), &comp);
        assert_eq!(e.nodes, p.ocp.nodes);
        assert!((e.h_min_m - p.ocp.h_min_m).abs() < 1e-12);
        for (r, prob) in [(&e.ds, p.clone()), (&e.no_ds, p.without_wind())] {
            let Some(r) = r else { continue };
            let m = prob.ocp.nodes;
            assert_eq!(r.controls.len(), m, "{}", c.id);
            assert_eq!(r.states.len(), m + 1, "{}", c.id);
            assert!(r.turn_sign.abs() == 1.0);
            assert!(r.tf_s >= prob.ocp.tf_min_s - 1e-6 && r.tf_s <= prob.ocp.tf_max_s + 1e-6);
            // One full turn in the record's sense, the other states periodic.
            let (x0, xm) = (r.states[0], r.states[m]);
            let turn = xm[1] - x0[1];
            assert!(
                (turn - r.turn_sign * std::f64::consts::TAU).abs() < 1e-3,
                "{}",
                c.id
            );
            for q in [0, 2, 3, 4, 5] {
                assert!((xm[q] - x0[q]).abs() < 1e-3, "{} state {q}", c.id);
            }
            // The search's own re-integration agreed with the transcription.
            let tol = (0.005 * r.avg_net_power_w.abs()).max(0.2);
            assert!(
                (r.reintegrated_w - r.avg_net_power_w).abs() <= tol,
                "{}: {} vs {}",
                c.id,
                r.reintegrated_w,
                r.avg_net_power_w
            );
        }
        with_ds += e.ds.is_some() as usize;
        assert!(e.no_ds.is_some(), "{}: no no-DS cycle", c.id);
    }
    // Every case the data holds has its DS cycle.
    assert_eq!(with_ds, d.cases.len());
}

/// A few cases, the cheapest available (companion settings, `M = 40`, else the paper's):
/// day, dusk and night.
fn cheap_cases() -> Vec<&'static BestKnownCase> {
    let d = data();
    let mut all: Vec<&BestKnownCase> = d.cases.iter().filter(|e| e.ds.is_some()).collect();
    all.sort_by_key(|e| e.nodes);
    let at = |lo: f64, hi: f64| {
        all.iter()
            .find(|e| (lo..hi).contains(&e.condition.solar_time_h))
            .copied()
    };
    [at(10.0, 14.0), at(17.0, 19.5), at(0.0, 3.0)]
        .into_iter()
        .flatten()
        .collect()
}

#[test]
fn stored_cycles_are_cycles_of_their_problems() {
    let (ac, comp) = settings();
    let set = SearchSettings::default();
    let cases = cheap_cases();
    assert!(cases.len() >= 2);
    for e in cases {
        let p = e.condition.problem(&ac.aircraft(), &comp);
        for (r, prob) in [(&e.ds, p.clone()), (&e.no_ds, p.without_wind())] {
            let Some(r) = r else { continue };
            let sol = r.to_solution().unwrap();
            // The transcription's own energies at the stored point give its power.
            let tr = Transcription::new(&prob, sol.turn_sign);
            let z = tr.pack(&sol).unwrap();
            let avg = tr.energy_totals(&z).sp_j() / sol.tf_s;
            assert!(
                (avg - r.avg_net_power_w).abs() < 0.05,
                "{}: {avg} vs {}",
                e.condition.id,
                r.avg_net_power_w
            );
            // An accurate re-integration agrees and closes every interval.
            let chk = reintegrate(&prob, &sol, 48);
            assert!(chk.agrees(&set), "{}: {chk:?}", e.condition.id);
        }
    }
}

#[test]
fn the_best_known_is_not_below_a_default_solve() {
    let (ac, comp) = settings();
    for e in cheap_cases().into_iter().take(2) {
        let p = e.condition.problem(&ac.aircraft(), &comp);
        let sqp = SqpSettings {
            threads: 1,
            ..SqpSettings::default()
        };
        let s = solve_cycle(&p, &sqp, None).unwrap();
        let best = e.ds.as_ref().unwrap().avg_net_power_w;
        if s.converged {
            assert!(
                best >= s.avg_net_power_w - 0.05,
                "{}: best known {best} W, default solve {} W",
                e.condition.id,
                s.avg_net_power_w
            );
        }
    }
}
