//! Offline replay of the shipped dusk plan (`params/companion/warm_paper_dusk.json`),
//! without sockets: (1) the plan's own controls replayed open-loop through the library's
//! RK4 reproduce its energies, and the same controls through the SITL's attitude path
//! (first-order roll/pitch lag, `cl_from_attitude`, pitch limits) are printed for
//! comparison; (2) the companion's tracker closing the loop on a replica of that attitude
//! path for 20 cycles stays airborne and gains energy (figures printed against the plan's).
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use dynsoar::physics::attitude::{attitude_from_controls, cl_from_attitude};
use dynsoar::physics::dynamics::{Control, FlightModel};
use dynsoar::physics::frames::paper_heading_to_true_rad;
use dynsoar::physics::integrate::integrate_interval_f64;
use dynsoar::physics::sun::Sun;
use dynsoar::physics::wind::{WindField, WindProfile};
use dynsoar::runtime::companion::plan::Plan;
use dynsoar::runtime::companion::planner::{self, PlanRequest, Warm, WarmCache, WarmRecord};
use dynsoar::runtime::companion::tracker::{self, Gains, Measured};

/// The SITL scenario's attitude time constant and pitch limits (params/sitl/paper_dusk.toml
/// and the autopilot defaults).
const TAU_S: f64 = 0.25;
const PITCH_LIMIT_RAD: f64 = 0.785_398_163_397_448_3;
const CL_MIN: f64 = -0.5;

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

fn record() -> WarmRecord {
    let text = std::fs::read_to_string(
        std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("params/companion/warm_paper_dusk.json"),
    )
    .unwrap();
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
        nodes: 40,
        control_rate_weight_w: dynsoar::config::companion::load_or_default(None)
            .unwrap()
            .planner
            .control_rate_weight_w,
        objective: 0,
        max_iter: 2000,
        deadline: std::time::Instant::now() + std::time::Duration::from_secs(120),
        with_no_wind: false,
        soc: 0.8,
        warm: Warm::from_record(record()),
        warm_no_wind: None,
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
    let k = 1.0 - (-dt / TAU_S).exp();
    let n = (p.tf_s / dt).round() as usize;
    let mut out = Vec::new();
    for lag in [false, true] {
        let mut x = p.states[0];
        let (_, u0) = p.sample(0.0);
        let mut roll = u0.mu_rad;
        let mut pitch = attitude_from_controls(&ac, x.gamma_rad, u0.mu_rad, u0.cl).1;
        let (mut sun, mut thrust) = (0.0, 0.0);
        for s in 0..n {
            let (xp, up) = p.sample(s as f64 * dt);
            let u = if lag {
                // Commands: the plan's bank, and the pitch that gives its C_L on its flight path.
                let pc = attitude_from_controls(&ac, xp.gamma_rad, up.mu_rad, up.cl)
                    .1
                    .clamp(-PITCH_LIMIT_RAD, PITCH_LIMIT_RAD);
                roll += (up.mu_rad - roll) * k;
                pitch += (pc - pitch) * k;
                let cl = cl_from_attitude(&ac, pitch, x.gamma_rad, roll).clamp(CL_MIN, ac.cl_max);
                Control {
                    mu_rad: roll,
                    cl,
                    thrust_n: up.thrust_n,
                }
            } else {
                up
            };
            let (x1, e) = integrate_interval_f64(&model, &x, &u, dt, 1, dir, i1);
            sun += e.sun_j;
            thrust += e.thrust_j;
            x = x1;
        }
        eprintln!(
            "open loop over one cycle, {}: E_sun {sun:.0} J, E_T {thrust:.0} J, E_sp {:.0} J (plan {:.0} / {:.0} / {planned:.0} J)",
            if lag { "through the 0.25 s attitude lag" } else { "ideal controls" },
            sun - thrust,
            p.energy.sun_j,
            p.energy.thrust_j
        );
        out.push(sun - thrust);
    }
    // The library integrates the plan's controls to the plan's energy (100 Hz vs the plan's
    // 3 RK4 substeps per interval).
    assert!(
        (out[0] - planned).abs() < 0.03 * planned.abs(),
        "{} vs {planned}",
        out[0]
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

/// Closed loop: replica plant (lag, limits, cl_from_attitude) at 100 Hz, the companion's tracker at 25 Hz.
fn fly(
    plan: &Plan,
    tau: f64,
    slew: f64,
    n_cycles: f64,
    mut sp_fn: impl FnMut(&Plan, f64, &Measured, (f64, f64)) -> (f64, f64, f64),
) -> Flown {
    let (afile, _, dir, i1) = env();
    let ac = afile.aircraft();
    let model = FlightModel::new(ac, WindField::new(WindProfile::PAPER));
    let dt: f64 = 0.01;
    let k = 1.0 - (-dt / tau).exp();
    let mut x = plan.states[0];
    let (_, u0) = plan.sample(0.0);
    let mut roll = u0.mu_rad;
    let mut pitch = attitude_from_controls(&ac, x.gamma_rad, u0.mu_rad, u0.cl).1;
    let mut cmd = (roll, pitch, u0.thrust_n / ac.thrust_max_n);
    let mut phase: Option<f64> = None;
    let mut last_t = 0.0;
    let mut en = [0.0; 4];
    let me0 = model.mechanical_energy_j(&x);
    let mut cycles: f64 = 0.0;
    let mut min_h = f64::INFINITY;
    let mut eh2 = 0.0;
    let mut neh: f64 = 0.0;
    let mut t = 0.0;
    let mut steps = 0usize;
    // First cycle boundary: start counting at the first wrap.
    let mut e_at_wrap: Option<([f64; 4], f64, f64)> = None;
    let mut first: Option<([f64; 4], f64, f64)> = None;
    while t < 400.0 {
        if steps % 4 == 0 {
            let m = Measured {
                airspeed_mps: x.v_mps,
                yaw_rad: paper_heading_to_true_rad(x.psi_rad, 0.0),
                h_m: x.h_m,
                climb_mps: x.v_mps * x.gamma_rad.sin(),
                roll_rad: roll,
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
                    let me = model.mechanical_energy_j(&x);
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
            cmd = sp_fn(plan, ph, &m, (roll, pitch));
        }
        let rc = cmd.0.clamp(-ac.bank_max_rad, ac.bank_max_rad);
        let pc = cmd.1.clamp(-45f64.to_radians(), 45f64.to_radians());
        roll += (rc - roll) * k;
        pitch += (pc - pitch) * k;
        let cl = cl_from_attitude(&ac, pitch, x.gamma_rad, roll).clamp(-0.5, ac.cl_max);
        let u = Control {
            mu_rad: roll,
            cl,
            thrust_n: cmd.2.clamp(0.0, 1.0) * ac.thrust_max_n,
        };
        let (x1, ee) = integrate_interval_f64(&model, &x, &u, dt, 1, dir, i1);
        let a = ee.to_array();
        for kk in 0..4 {
            en[kk] += a[kk];
        }
        x = x1;
        x.psi_rad = dynsoar::physics::frames::wrap_pi(x.psi_rad);
        t += dt;
        steps += 1;
        if first.is_some() {
            min_h = min_h.min(x.h_m);
        }
        if x.h_m <= 0.0 {
            break;
        }
    }
    let _ = me0;
    let (e1, m1, t1) = first.unwrap_or((en, 0.0, 0.0));
    let (e2, m2, t2) = e_at_wrap.unwrap_or((en, 0.0, 0.0));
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
    let f = fly(&p, TAU_S, g.phase_slew, 20.0, move |plan, ph, m, _| {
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
        "closed loop, 20 cycles: {:.2} s per cycle (plan {:.2}), E_sp {:.0} J per cycle (plan {:.0}, {:+.0} %), E_sun {:.0} ({:.0}), E_T {:.0} ({:.0}), min h {:.1} m, rms height error {:.1} m",
        f.t, p.tf_s, f.e_sp, p.energy.sp_j(), 100.0 * (f.e_sp / p.energy.sp_j() - 1.0),
        f.sun, p.energy.sun_j, f.thrust, p.energy.thrust_j, f.min_h, f.rms_eh
    );
    assert!(f.cycles >= 20.0, "only {} cycles", f.cycles);
    assert!(f.min_h > 1.5, "min height {}", f.min_h);
    assert!(f.e_sp > 0.0, "no energy gained: {}", f.e_sp);
    // The per-cycle mechanical energy is periodic (what the battery records is E_sp).
    assert!(f.d_mech.abs() < 0.05 * f.e_sp.abs(), "{}", f.d_mech);
    // The smooth plan is flyable: its prediction holds within the 15 %.
    let ratio = f.e_sp / p.energy.sp_j();
    assert!(
        (ratio - 1.0).abs() <= 0.15,
        "flown {:.0} J vs planned {:.0} J",
        f.e_sp,
        p.energy.sp_j()
    );
}

/// Regenerates `params/companion/warm_paper_dusk.json` (run by hand after changing the
/// planner's settings: `cargo test --release --test companion_replay -- --ignored`): a cold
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
        nodes: cfg.planner.nodes,
        control_rate_weight_w: cfg.planner.control_rate_weight_w,
        objective: 0,
        max_iter: cfg.planner.max_iter,
        deadline: std::time::Instant::now() + std::time::Duration::from_secs(600),
        with_no_wind: true,
        soc: 0.8,
        warm: None,
        warm_no_wind: None,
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
        &std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("params/companion/warm_paper_dusk.json"),
        &cache,
    )
    .unwrap();
}
