//! Offline replay of the shipped dusk plan (`params/companion/warm_paper_dusk.json`),
//! without sockets: (1) the plan's own controls replayed open-loop through the library's
//! RK4 reproduce its energies, and the same commands through the SITL's plant and autopilot
//! (`dynsoar_sitl`, the attitude response and limits of `params/sitl/paper_dusk.toml`) are
//! printed for comparison; (2) the companion's tracker closing the loop on that plant and
//! autopilot (GUIDED, SET_ATTITUDE_TARGET semantics) for 20 cycles stays airborne and gains
//! energy (figures printed against the plan's).
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use dynsoar::physics::attitude::attitude_from_controls;
use dynsoar::physics::dynamics::FlightModel;
use dynsoar::physics::integrate::integrate_interval_f64;
use dynsoar::physics::sun::Sun;
use dynsoar::physics::wind::{WindField, WindProfile};
use dynsoar::runtime::companion::plan::Plan;
use dynsoar::runtime::companion::planner::{self, PlanRequest, Warm, WarmCache, WarmRecord};
use dynsoar::runtime::companion::tracker::{self, Gains, Measured};
use dynsoar::runtime::mav::PlaneMode;
use dynsoar_sitl::plant::Actuation;
use dynsoar_sitl::{build, vehicle::Sitl, BuildOptions};
use std::path::{Path, PathBuf};

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

/// The SITL (plant and autopilot, no network) of the dusk scenario in GUIDED, with the
/// aircraft put on the plan's first state.
fn sitl_at(plan: &Plan) -> Sitl {
    let mut s = build(
        &repo().join("params/sitl/paper_dusk.toml"),
        &BuildOptions {
            mode: Some("GUIDED".into()),
            ..BuildOptions::default()
        },
    )
    .unwrap()
    .sitl;
    let ac = s.plant.model.aircraft;
    let (_, u0) = plan.sample(0.0);
    s.plant.state = plan.states[0];
    s.plant.roll_rad = u0.mu_rad;
    s.plant.pitch_rad = attitude_from_controls(&ac, plan.states[0].gamma_rad, u0.mu_rad, u0.cl).1;
    s.ap.enter_mode(PlaneMode::Guided, &s.plant);
    s
}

fn env() -> (dynsoar::config::aircraft::AircraftFile, Sun, [f64; 3], f64) {
    let afile = dynsoar::config::aircraft::load_or_default(None).unwrap();
    let ac = afile.aircraft();
    let t0 = dynsoar::physics::ephemeris::parse_utc_iso8601("2026-06-30T18:04:30Z").unwrap();
    let sp = dynsoar::physics::ephemeris::sun_position(45.0, 0.0, t0).unwrap();
    let sun = Sun::from_ephemeris(&sp);
    let dir = sun.dir_wind_frame(0.0);
    let i1 = ac.solar.i1_w(sun.irradiance_w_m2, ac.wing_area_m2);
    (afile, sun, dir, i1)
}

/// The air of the dusk scenario's home altitude, which its plant flies in.
fn scenario_density() -> f64 {
    let sc = dynsoar::config::scenario::load(&repo().join("params/sitl/paper_dusk.toml")).unwrap();
    dynsoar::physics::atmosphere::isa_density_kg_m3(sc.home.alt_msl_m)
}

fn record() -> WarmRecord {
    let text =
        std::fs::read_to_string(repo().join("params/companion/warm_paper_dusk.json")).unwrap();
    let c: WarmCache = serde_json::from_str(&text).unwrap();
    c.ds.unwrap()
}

/// The converged plan the companion would fly: a warm re-solve from the shipped cache with the
/// shipped planner settings (control-smoothness penalty included).
fn plan() -> Plan {
    let (afile, sun, _, _) = env();
    let req = PlanRequest {
        aircraft: afile,
        wind: WindField::new(WindProfile::PAPER),
        sun,
        attenuation: 1.0,
        h_clearance_m: 2.5,
        air_density_kg_m3: scenario_density(),
        nodes: 40,
        control_rate_weight_w: dynsoar::config::companion::load_or_default(None)
            .unwrap()
            .planner
            .control_rate_weight_w,
        objective: dynsoar::optim::Objective::AvgPower,
        max_iter: 2000,
        deadline: std::time::Instant::now() + std::time::Duration::from_secs(120),
        with_no_wind: false,
        soc: 0.8,
        warm: Warm::from_record(record()),
        warm_no_wind: None,
        full_search: false,
    };
    planner::solve(req)
        .plan
        .expect("the warm re-solve converges")
}

#[test]
fn plan_controls_replayed_open_loop_reproduce_its_energy() {
    let (afile, _, dir, i1) = env();
    let ac = afile.aircraft();
    let model = FlightModel::new(ac, WindField::new(WindProfile::PAPER));
    let p = plan();
    let planned = p.energy.sp_j();
    let dt: f64 = 0.01;
    let n = (p.tf_s / dt).round() as usize;
    // The plan's controls through the library's RK4.
    let mut x = p.states[0];
    let (mut sun, mut thrust) = (0.0, 0.0);
    for s in 0..n {
        let (_, up) = p.sample(s as f64 * dt);
        let (x1, e) = integrate_interval_f64(&model, &x, &up, dt, 1, dir, i1);
        sun += e.sun_j;
        thrust += e.thrust_j;
        x = x1;
    }
    // The same commands (the plan's bank, and the pitch that gives its C_L on its flight
    // path) through the SITL's autopilot and plant.
    let mut s = sitl_at(&p);
    let lim = s.ap.roll_limit_rad(&s.plant);
    let (sun0, thr0) = (s.plant.totals.sun_j, s.plant.totals.thrust_j);
    for k in 0..n {
        let (xp, up) = p.sample(k as f64 * dt);
        let pc = attitude_from_controls(&ac, xp.gamma_rad, up.mu_rad, up.cl).1;
        let t = s.plant.t_s;
        s.ap.attitude_target(
            t,
            Some((up.mu_rad, pc)),
            Some(up.thrust_n / ac.thrust_max_n),
            lim,
        );
        let cmd: Actuation = s.ap.update(&s.plant);
        s.plant.step(&cmd);
    }
    let sitl_sun = s.plant.totals.sun_j - sun0;
    let sitl_thrust = s.plant.totals.thrust_j - thr0;
    eprintln!(
        "open loop over one cycle: ideal controls E_sun {sun:.0} J, E_T {thrust:.0} J, E_sp {:.0} J; \
         through the SITL's attitude response E_sun {sitl_sun:.0} J, E_T {sitl_thrust:.0} J, E_sp {:.0} J \
         (plan {:.0} / {:.0} / {planned:.0} J)",
        sun - thrust,
        sitl_sun - sitl_thrust,
        p.energy.sun_j,
        p.energy.thrust_j
    );
    // The library integrates the plan's controls to the plan's energy (100 Hz vs the plan's
    // 3 RK4 substeps per interval).
    let ideal = sun - thrust;
    assert!(
        (ideal - planned).abs() < 0.03 * planned.abs(),
        "{ideal} vs {planned}"
    );
}

struct Flown {
    cycles: f64,
    e_sp: f64,
    sun: f64,
    thrust: f64,
    d_mech: f64,
    min_h: f64,
    t: f64,
    rms_eh: f64,
}

/// Closed loop: the SITL's plant and autopilot at 100 Hz (attitude response and limits of
/// the dusk scenario), the companion's tracker at 25 Hz sending attitude targets as
/// SET_ATTITUDE_TARGET would.
fn fly(
    plan: &Plan,
    slew: f64,
    n_cycles: f64,
    mut sp_fn: impl FnMut(&Plan, f64, &Measured, (f64, f64)) -> (f64, f64, f64),
) -> Flown {
    let mut s = sitl_at(plan);
    let lim = s.ap.roll_limit_rad(&s.plant);
    let mut phase: Option<f64> = None;
    let mut last_t = 0.0;
    let mut cycles: f64 = 0.0;
    let mut min_h = f64::INFINITY;
    let mut eh2 = 0.0;
    let mut neh: f64 = 0.0;
    let mut steps = 0usize;
    // Energies at the cycle boundaries: ([E_sun, E_T], mechanical energy, time).
    let mut e_at_wrap: Option<([f64; 2], f64, f64)> = None;
    let mut first: Option<([f64; 2], f64, f64)> = None;
    while s.plant.t_s < 400.0 {
        let t = s.plant.t_s;
        if steps.is_multiple_of(4) {
            let x = s.plant.state;
            let m = Measured {
                airspeed_mps: x.v_mps,
                rho_kg_m3: s.plant.model.rho_kg_m3,
                yaw_rad: s.plant.yaw_rad(),
                h_m: x.h_m,
                climb_mps: x.v_mps * x.gamma_rad.sin(),
                roll_rad: s.plant.roll_rad,
            };
            let dtp = t - last_t;
            let pred = phase.map(|p| p + dtp);
            let ph = match pred {
                None => tracker::phase(plan, m.yaw_rad, 0.0, None).unwrap_or(0.0),
                Some(pp) => {
                    let pp = pp.rem_euclid(plan.tf_s);
                    match tracker::phase(plan, m.yaw_rad, 0.0, Some(pp)) {
                        Some(hh) => {
                            let mut d = hh - pp;
                            if d > 0.5 * plan.tf_s {
                                d -= plan.tf_s;
                            } else if d < -0.5 * plan.tf_s {
                                d += plan.tf_s;
                            }
                            let lim = slew * dtp;
                            (pp + d.clamp(-lim, lim)).rem_euclid(plan.tf_s)
                        }
                        None => pp,
                    }
                }
            };
            if let Some(prev) = phase {
                if ph + 0.5 * plan.tf_s < prev {
                    let en = [s.plant.totals.sun_j, s.plant.totals.thrust_j];
                    let me = s.plant.mechanical_energy_j();
                    if first.is_none() {
                        first = Some((en, me, t));
                    } else {
                        cycles += 1.0;
                    }
                    e_at_wrap = Some((en, me, t));
                    if cycles >= n_cycles {
                        break;
                    }
                }
            }
            phase = Some(ph);
            last_t = t;
            let (xs, _) = plan.sample(ph);
            if first.is_some() {
                eh2 += (xs.h_m - x.h_m).powi(2);
                neh += 1.0;
            }
            let (r, p, th) = sp_fn(plan, ph, &m, (s.plant.roll_rad, s.plant.pitch_rad));
            s.ap.attitude_target(t, Some((r, p)), Some(th.clamp(0.0, 1.0)), lim);
        }
        let cmd = s.ap.update(&s.plant);
        s.plant.step(&cmd);
        steps += 1;
        if first.is_some() {
            min_h = min_h.min(s.plant.state.h_m);
        }
        if s.plant.ground.is_some() {
            break;
        }
    }
    let zero = ([0.0; 2], 0.0, 0.0);
    let (e1, m1, t1) = first.unwrap_or(zero);
    let (e2, m2, t2) = e_at_wrap.unwrap_or(zero);
    let n = cycles.max(1.0);
    Flown {
        cycles,
        e_sp: ((e2[0] - e1[0]) - (e2[1] - e1[1])) / n,
        sun: (e2[0] - e1[0]) / n,
        thrust: (e2[1] - e1[1]) / n,
        d_mech: (m2 - m1) / n,
        min_h,
        t: (t2 - t1) / n,
        rms_eh: (eh2 / neh.max(1.0)).sqrt(),
    }
}

#[test]
fn the_tracker_flies_twenty_cycles_through_the_attitude_lag_and_gains_energy() {
    let (afile, ..) = env();
    let ac = afile.aircraft();
    let p = plan();
    let g = Gains::default_settings();
    let f = fly(&p, g.phase_slew, 20.0, move |plan, ph, m, _| {
        let s = tracker::setpoint(
            plan,
            &ac,
            dynsoar::physics::constants::G_MPS2,
            &g,
            ph,
            0.0,
            m,
        );
        (s.roll_rad, s.pitch_rad, s.thrust)
    });
    eprintln!(
        "closed loop through the SITL, 20 cycles: {:.2} s per cycle (plan {:.2}), E_sp {:.0} J per cycle (plan {:.0}, {:+.0} %), E_sun {:.0} ({:.0}), E_T {:.0} ({:.0}), min h {:.1} m, rms height error {:.1} m",
        f.t, p.tf_s, f.e_sp, p.energy.sp_j(), 100.0 * (f.e_sp / p.energy.sp_j() - 1.0),
        f.sun, p.energy.sun_j, f.thrust, p.energy.thrust_j, f.min_h, f.rms_eh
    );
    assert!(f.cycles >= 20.0, "only {} cycles", f.cycles);
    assert!(f.min_h > 1.5, "min height {}", f.min_h);
    assert!(f.e_sp > 0.0, "no energy gained: {}", f.e_sp);
    // The per-cycle mechanical energy is periodic (what the battery records is E_sp).
    assert!(f.d_mech.abs() < 0.05 * f.e_sp.abs(), "{}", f.d_mech);
    // The smooth plan is flyable: its prediction holds within 15 %.
    let ratio = f.e_sp / p.energy.sp_j();
    assert!(
        (ratio - 1.0).abs() <= 0.15,
        "flown {:.0} J vs planned {:.0} J",
        f.e_sp,
        p.energy.sp_j()
    );
}

/// Regenerates `params/companion/warm_paper_dusk.json` (run by hand after changing the
/// planner's settings: `cargo test --release -p dynsoar-sitl --test companion_replay -- --ignored`): a cold
/// multistart of the DS cycle and of the no-wind comparison for the dusk case with the
/// shipped planner settings (M = 40, the shipped smoothness weight, clearance
/// `h_min + margin + plan_clearance` = 2.5 m).
#[test]
#[ignore]
fn regenerate_warm_cache() {
    let (afile, sun, _, _) = env();
    let cfg = dynsoar::config::companion::load_or_default(None).unwrap();
    let req = PlanRequest {
        aircraft: afile,
        wind: WindField::new(WindProfile::PAPER),
        sun,
        attenuation: 1.0,
        h_clearance_m: cfg.envelope.h_min_m
            + cfg.envelope.h_margin_m
            + cfg.envelope.plan_clearance_m,
        air_density_kg_m3: dynsoar::physics::constants::RHO_SEA_LEVEL_KG_M3,
        nodes: cfg.planner.nodes,
        control_rate_weight_w: cfg.planner.control_rate_weight_w,
        objective: dynsoar::optim::Objective::AvgPower,
        max_iter: cfg.planner.max_iter,
        deadline: std::time::Instant::now() + std::time::Duration::from_secs(600),
        with_no_wind: true,
        soc: 0.8,
        warm: None,
        warm_no_wind: None,
        full_search: false,
    };
    let out = planner::solve(req);
    let p = out.plan.expect("cold solve converges");
    eprintln!(
        "DS {:.1} W (E_sp {:.0} J), no wind {:?} W",
        p.avg_net_power_w,
        p.energy.sp_j(),
        out.no_wind_power_w
    );
    let cache = WarmCache {
        ds: out.warm.map(|w| w.record()),
        no_wind: out.warm_no_wind.map(|w| w.record()),
    };
    assert!(cache.ds.is_some() && cache.no_wind.is_some());
    planner::write_cache(
        &repo().join("params/companion/warm_paper_dusk.json"),
        &cache,
    )
    .unwrap();
}
