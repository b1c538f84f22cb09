//! `dynsoar optimize`: one energy-optimal periodic dynamic-soaring loiter cycle (paper section
//! 4.1), and `dynsoar bench optimizer`.

use anyhow::{bail, Context};
use dynsoar::config::{aircraft, environment, problem_from_files, solver};
use dynsoar::optim::atlas::Atlas;
use dynsoar::optim::{
    problem_with_sun, solve_cycle, CycleProblem, CycleSolution, Objective, SqpSettings,
};
use dynsoar::physics::ephemeris::{parse_utc_iso8601, sun_position};
#[cfg(feature = "plot")]
use dynsoar::physics::integrate::integrate_interval_f64;
#[cfg(feature = "plot")]
use dynsoar::physics::solar::wing_normal;
use dynsoar::physics::sun::{paper_sun, Sun};
use std::path::PathBuf;
use std::time::Instant;

/// Arguments of `dynsoar optimize`.
#[derive(clap::Args, Debug)]
#[command(
    after_help = "Examples:\n  dynsoar optimize\n  dynsoar optimize --no-ds --json\n  dynsoar optimize --day 180 --solar-time 12:00 --nodes 60 --plot cycle.png --csv cycle.csv\n  dynsoar optimize --lat 45 --lon 7.6 --utc 2026-06-29T18:00:00Z\n\nDefaults: the embedded paper glider (Table 1's solar reading eta_sc*eta_asc = 0.16) and the\npaper dusk case (day 180, 18:00 solar time, 45 deg N, V_R = 8 m/s, p = 0.25, H_R = 20 m),\nh_min = 1 m. The trajectory is in the wind-aligned paper frame of eq. 7: x downwind, y left of\ndownwind, h up, psi from +y toward +x."
)]
pub struct Args {
    /// Aircraft file (default: embedded paper glider).
    #[arg(long)]
    pub aircraft: Option<PathBuf>,
    /// Environment file: wind, air, site (default: embedded paper dusk case).
    #[arg(long)]
    pub env: Option<PathBuf>,
    /// Solver settings file (default: embedded params/solver/default.toml).
    #[arg(long)]
    pub solver: Option<PathBuf>,
    /// Day of the year for the paper's sun model (eq. 2-3); overrides the environment file.
    #[arg(long)]
    pub day: Option<f64>,
    /// Local solar time HH:MM or decimal hours (paper sun model).
    #[arg(long)]
    pub solar_time: Option<String>,
    /// Latitude, deg north (with --utc: accurate ephemeris).
    #[arg(long, allow_negative_numbers = true)]
    pub lat: Option<f64>,
    /// Longitude, deg east (with --utc).
    #[arg(long, allow_negative_numbers = true)]
    pub lon: Option<f64>,
    /// UTC time ISO 8601 (e.g. 2026-06-29T18:00:00Z): use the SPA ephemeris.
    #[arg(long)]
    pub utc: Option<String>,
    /// No dynamic soaring: the same aircraft in the same sun with no wind.
    #[arg(long)]
    pub no_ds: bool,
    /// Objective.
    #[arg(long, value_enum)]
    pub objective: Option<Objective>,
    /// Shooting intervals M.
    #[arg(long)]
    pub nodes: Option<usize>,
    /// Eq. 36 clearance h_min, m.
    #[arg(long)]
    pub h_min: Option<f64>,
    /// Maximum thrust, N (default: aircraft file).
    #[arg(long)]
    pub thrust_max_n: Option<f64>,
    /// Minimum airspeed, m/s (default: aircraft file).
    #[arg(long)]
    pub v_min: Option<f64>,
    /// Lower bound of the cycle time, s.
    #[arg(long)]
    pub tf_min: Option<f64>,
    /// Upper bound of the cycle time, s.
    #[arg(long)]
    pub tf_max: Option<f64>,
    /// Let the heading reverse within the cycle (default: monotonic, a true loiter).
    #[arg(long)]
    pub free_heading: bool,
    /// Control-smoothness penalty weight, W (see `ocp.control_rate_weight_w`; 10 gives
    /// plans an autopilot can fly; default 0: the paper's bang-bang optimum).
    #[arg(long, value_name = "W")]
    pub smooth_w: Option<f64>,
    /// One start only (no multistart).
    #[arg(long)]
    pub single_start: bool,
    /// Wall-clock limit, s.
    #[arg(long)]
    pub time_limit: Option<f64>,
    /// Start also from this atlas file's nearest cycles instead of the shipped atlas
    /// (`dynsoar atlas build`); a file that is corrupt or built for another aircraft or M is
    /// refused with a warning and the solve runs without it.
    #[arg(long, value_name = "FILE", conflicts_with = "no_atlas")]
    pub atlas: Option<PathBuf>,
    /// No atlas starts: the circles of the cold multistart only.
    #[arg(long)]
    pub no_atlas: bool,
    /// Print one JSON object instead of the summary.
    #[arg(long)]
    pub json: bool,
    /// Write the trajectory as CSV (nodes; controls of the interval that starts there).
    #[arg(long)]
    pub csv: Option<PathBuf>,
    /// Write a PNG plot (3-D path with projections, sun and wing normals; states and controls;
    /// energy components).
    #[arg(long)]
    pub plot: Option<PathBuf>,
    /// Write the transcribed problem (model, sun, OCP settings, variable layout, scales,
    /// bounds, the default single-start initial point and the Rust model's values there) as
    /// JSON to FILE before solving, for rebuilding it elsewhere (tools/ipopt_peer.py).
    #[arg(long, value_name = "FILE")]
    pub export_ocp: Option<PathBuf>,
}

/// What produced a result (for the summary and the JSON).
struct Provenance {
    aircraft: String,
    solar_reading: f64,
    env: String,
    sun: String,
}

fn build_problem(a: &Args) -> anyhow::Result<(CycleProblem, SqpSettings, Provenance)> {
    let ac = aircraft::load_or_default(a.aircraft.as_deref())?;
    let env = environment::load_or_default(a.env.as_deref())?;
    let sf = solver::load_or_default(a.solver.as_deref())?;
    let mut ocp = sf.ocp_settings(&ac.aircraft());
    if let Some(v) = a.nodes {
        ocp.nodes = v;
    }
    if let Some(v) = a.h_min {
        ocp.h_min_m = v;
    }
    if let Some(v) = a.thrust_max_n {
        ocp.thrust_max_n = v;
    }
    if let Some(v) = a.v_min {
        ocp.v_min_mps = v;
    }
    if let Some(v) = a.tf_min {
        ocp.tf_min_s = v;
    }
    if let Some(v) = a.tf_max {
        ocp.tf_max_s = v;
    }
    if a.free_heading {
        ocp.free_heading = true;
    }
    if let Some(v) = a.smooth_w {
        if !(v.is_finite() && (0.0..=1000.0).contains(&v)) {
            anyhow::bail!("--smooth-w must be within 0-1000 W (got {v})");
        }
        ocp.control_rate_weight_w = v;
    }
    if let Some(o) = a.objective {
        ocp.objective = o;
    }
    let site = &env.site;
    let lat = a.lat.unwrap_or(site.lat_deg);
    let (sun, sun_desc): (Sun, String) = if let Some(u) = a.utc.as_deref() {
        let t = parse_utc_iso8601(u).with_context(|| {
            format!("`{u}` is not an ISO 8601 UTC time like 2026-06-29T18:00:00Z")
        })?;
        let lon = a.lon.unwrap_or(site.lon_deg);
        let p = sun_position(lat, lon, t).context("ephemeris failed for these inputs")?;
        (
            Sun::from_ephemeris(&p),
            format!("SPA, lat {lat} lon {lon}, {u}"),
        )
    } else if a.day.is_some() || a.solar_time.is_some() || a.lat.is_some() || site.utc.is_none() {
        let day = a.day.unwrap_or(site.day);
        let t = match a.solar_time.as_deref() {
            Some(s) => super::sun::parse_hours(s)?,
            None => site.solar_time_h,
        };
        (
            paper_sun(lat, day, t),
            format!("paper eqs. 2-3, lat {lat}, day {day}, solar time {t:.2} h"),
        )
    } else {
        let p = problem_from_files(&ac, &env, ocp.clone());
        let _ = p;
        let t = site
            .utc
            .as_deref()
            .and_then(parse_utc_iso8601)
            .context("site.utc")?;
        let sp = sun_position(lat, site.lon_deg, t).context("ephemeris failed")?;
        (Sun::from_ephemeris(&sp), format!("SPA from {}", env.name))
    };
    let mut problem =
        problem_with_sun(ac.aircraft(), env.wind_field(), &sun, site.attenuation, ocp);
    problem.model.rho_kg_m3 = env.air.rho_kg_m3;
    problem.model.g_mps2 = env.air.g_mps2;
    if a.no_ds {
        problem = problem.without_wind();
    }
    if let Some(w) = floor_warning(&problem) {
        eprintln!("warning: {w}");
    }
    let mut sqp = sf.sqp_settings();
    if a.single_start {
        sqp.multistart = false;
    }
    if let Some(t) = a.time_limit {
        if !(t.is_finite() && t > 0.0) {
            bail!("--time-limit must be a positive number of seconds");
        }
        sqp.deadline = Some(Instant::now() + std::time::Duration::from_secs_f64(t));
    }
    let prov = Provenance {
        aircraft: format!(
            "{} ({})",
            ac.name,
            a.aircraft
                .as_ref()
                .map(|p| p.display().to_string())
                .unwrap_or_else(|| "embedded params/aircraft/paper_glider.toml".into())
        ),
        solar_reading: ac.solar.eta_sc * ac.solar.eta_asc,
        env: format!(
            "{} ({})",
            env.name,
            a.env
                .as_ref()
                .map(|p| p.display().to_string())
                .unwrap_or_else(|| "embedded params/environment/paper_dusk.toml".into())
        ),
        sun: sun_desc,
    };
    Ok((problem, sqp, prov))
}

/// Run `dynsoar optimize`.
pub fn run(a: Args) -> anyhow::Result<()> {
    if let (Some(p), false) = (&a.plot, dynsoar::mission::plot::ENABLED) {
        bail!(
            "--plot {}: {} (drop --plot, or build with the default features)",
            p.display(),
            dynsoar::mission::plot::DISABLED
        );
    }
    let (problem, sqp, prov) = build_problem(&a)?;
    if let Some(p) = &a.export_ocp {
        write_export(p, &problem, &sqp)?;
    }
    let spinner = if a.json {
        None
    } else {
        let s = indicatif::ProgressBar::new_spinner();
        s.set_message("optimising the cycle (multistart on all cores)...");
        s.enable_steady_tick(std::time::Duration::from_millis(120));
        Some(s)
    };
    let sol = solve_cold(&problem, &sqp, a.atlas.as_deref(), a.no_atlas)?;
    if let Some(s) = spinner {
        s.finish_and_clear();
    }
    if let Some(p) = &a.csv {
        write_csv(p, &sol)?;
    }
    if let Some(p) = &a.plot {
        plot(p, &problem, &sol)?;
    }
    if a.json {
        println!(
            "{}",
            serde_json::to_string(&to_json(&problem, &sol, &prov, a.no_ds))?
        );
    } else {
        print_summary(&problem, &sol, &prov, a.no_ds);
    }
    Ok(())
}

/// The cold solve of `optimize`: the shipped atlas (or `atlas`, or none) and the multistart.
fn solve_cold(
    problem: &CycleProblem,
    sqp: &SqpSettings,
    atlas: Option<&std::path::Path>,
    no_atlas: bool,
) -> anyhow::Result<CycleSolution> {
    use dynsoar::optim::starts::{solve_with_starts, StartStrategy};
    if atlas.is_none() && !no_atlas {
        return Ok(solve_cycle(problem, sqp, None)?);
    }
    let seeds = match atlas {
        Some(path) => match Atlas::load(path, &problem.model.aircraft, problem.ocp.nodes) {
            Ok(at) => at.starts(problem, dynsoar::optim::ATLAS_SEEDS),
            Err(e) => {
                eprintln!("warning: {e}; solving without it");
                Vec::new()
            }
        },
        None => Vec::new(),
    };
    let strategy = StartStrategy::cold(problem.ocp.nodes);
    Ok(solve_with_starts(problem, sqp, &strategy, &seeds)?)
}

/// `--export-ocp`: the transcription with the single default start's turn sign, plus the
/// SQP tolerances (so a peer solver can be run at matched tolerances).
fn write_export(
    path: &std::path::Path,
    problem: &CycleProblem,
    sqp: &SqpSettings,
) -> anyhow::Result<()> {
    let sign = dynsoar::optim::guess::default_starts(problem, false)
        .first()
        .map_or(1.0, |s| s.turn_sign);
    let mut v = dynsoar::optim::export::export_ocp(problem, sign);
    if let Some(o) = v.as_object_mut() {
        o.insert(
            "sqp".into(),
            serde_json::json!({
                "tol_kkt": sqp.tol_kkt,
                "tol_feas": sqp.tol_feas,
                "max_iter": sqp.max_iter,
                "termination": "scaled constraint violation (inf-norm) <= tol_feas; scaled stationarity and complementarity (inf-norm) / max(1, |mult|_inf / 100) <= tol_kkt",
            }),
        );
    }
    std::fs::write(path, serde_json::to_string(&v)?)
        .with_context(|| format!("writing {}", path.display()))
}

fn print_summary(p: &CycleProblem, s: &CycleSolution, prov: &Provenance, no_ds: bool) {
    let e = &s.energy;
    println!(
        "dynsoar optimize: one periodic loiter cycle{}",
        if no_ds {
            " (no dynamic soaring: no wind)"
        } else {
            ""
        }
    );
    println!(
        "  aircraft     {}  (eta_sc*eta_asc = {:.2}, I_1 = {:.1} W)",
        prov.aircraft, prov.solar_reading, p.i1_w
    );
    println!(
        "  environment  {}  wind {:?}",
        prov.env, p.model.wind.profile
    );
    println!(
        "  sun          {}  (paper frame {:.3?})",
        prov.sun, p.sun_dir
    );
    println!("  settings     M = {}, {} RK4 substeps, h_min = {} m, T_max = {} N, V_min = {} m/s, t_f in [{}, {}] s, {:?}{}",
        p.ocp.nodes, p.ocp.substeps, p.ocp.h_min_m, p.ocp.thrust_max_n, p.ocp.v_min_mps, p.ocp.tf_min_s, p.ocp.tf_max_s, p.ocp.objective,
        if p.ocp.free_heading { ", free heading" } else { ", monotonic heading" });
    println!("  status       {} after {} SQP iterations, {:.0} ms (QP {:.0} ms), KKT {:.1e}, violation {:.1e}",
        s.status.as_str(), s.iterations, s.solve_ms, s.qp_ms, s.kkt_residual, s.feas_residual);
    println!("  cycle        t_f = {:.2} s, turn {}, V {:.1}-{:.1} m/s, h {:.1}-{:.1} m, lowest wingtip {:.2} m",
        s.tf_s, if s.turn_sign > 0.0 { "psi increasing" } else { "psi decreasing" },
        s.states.iter().map(|x| x.v_mps).fold(f64::INFINITY, f64::min),
        s.states.iter().map(|x| x.v_mps).fold(f64::NEG_INFINITY, f64::max),
        s.states.iter().map(|x| x.h_m).fold(f64::INFINITY, f64::min),
        s.states.iter().map(|x| x.h_m).fold(f64::NEG_INFINITY, f64::max),
        s.min_clearance_m);
    println!("  energy/cycle E_sp = {:+.1} J  (E_sun {:.1}, E_T {:.1}, E_wind {:+.1}, E_D {:.1} J; eq. 15 closure {:+.2e} J)",
        e.sp_j(), e.sun_j, e.thrust_j, e.wind_j, e.drag_j, s.energy_closure_j);
    println!(
        "  power        average net {:+.2} W, peak thrust power {:.0} W",
        s.avg_net_power_w, s.p_thrust_max_w
    );
    if s.starts.len() > 1 {
        println!("  multistart   (best returned; local optima, no global claim)");
        for st in &s.starts {
            println!(
                "    {:<10} {:<18} {:+8.2} W  {:3} it",
                st.label,
                st.status.as_str(),
                st.avg_net_power_w,
                st.iterations
            );
        }
    }
}

fn to_json(
    p: &CycleProblem,
    s: &CycleSolution,
    prov: &Provenance,
    no_ds: bool,
) -> serde_json::Value {
    let e = &s.energy;
    let mut v = serde_json::json!({
        "converged": s.converged,
        "status": s.status.as_str(),
        "tf_s": s.tf_s,
        "avg_net_power_w": s.avg_net_power_w,
        "e_sp_j": e.sp_j(),
        "e_sun_j": e.sun_j,
        "e_thrust_j": e.thrust_j,
        "e_wind_j": e.wind_j,
        "e_drag_j": e.drag_j,
        "energy_closure_j": s.energy_closure_j,
        "p_thrust_max_w": s.p_thrust_max_w,
        "min_clearance_m": s.min_clearance_m,
        "h_min_m": s.h_min_m,
        "solve_ms": s.solve_ms,
        "qp_ms": s.qp_ms,
        "iterations": s.iterations,
        "kkt_residual": s.kkt_residual,
        "feas_residual": s.feas_residual,
        "turn_sign": s.turn_sign,
        "no_ds": no_ds,
        "nodes": s.controls.len(),
        "substeps": s.substeps,
        "i1_w": p.i1_w,
        "aircraft": prov.aircraft,
        "solar_reading": prov.solar_reading,
        "environment": prov.env,
        "sun": prov.sun,
        "sun_dir": p.sun_dir,
        "frame": "wind-aligned paper frame of eq. 7: x downwind, y left of downwind, h up (m); psi from +y toward +x; the wind blows along +x",
        "starts": s.starts.iter().map(|st| serde_json::json!({
            "label": st.label, "turn_sign": st.turn_sign, "status": st.status.as_str(),
            "avg_net_power_w": st.avg_net_power_w, "e_sp_j": st.e_sp_j, "iterations": st.iterations,
            "solve_ms": st.solve_ms})).collect::<Vec<_>>(),
        "trajectory": {
            "t_s": s.t_s,
            "v_mps": s.states.iter().map(|x| x.v_mps).collect::<Vec<_>>(),
            "psi_rad": s.states.iter().map(|x| x.psi_rad).collect::<Vec<_>>(),
            "gamma_rad": s.states.iter().map(|x| x.gamma_rad).collect::<Vec<_>>(),
            "h_m": s.states.iter().map(|x| x.h_m).collect::<Vec<_>>(),
            "x_m": s.states.iter().map(|x| x.x_m).collect::<Vec<_>>(),
            "y_m": s.states.iter().map(|x| x.y_m).collect::<Vec<_>>(),
            "mu_rad": s.controls.iter().map(|u| u.mu_rad).collect::<Vec<_>>(),
            "cl": s.controls.iter().map(|u| u.cl).collect::<Vec<_>>(),
            "thrust_n": s.controls.iter().map(|u| u.thrust_n).collect::<Vec<_>>(),
        }
    });
    // Outside the macro, whose recursion limit the object above reaches.
    v["qps"] = s.qps.into();
    v["qp_iterations"] = s.qp_iterations.into();
    v
}

fn write_csv(path: &std::path::Path, s: &CycleSolution) -> anyhow::Result<()> {
    use std::fmt::Write as _;
    let mut out = String::from("t_s,v_mps,psi_rad,gamma_rad,h_m,x_m,y_m,mu_rad,cl,thrust_n\n");
    for (k, x) in s.states.iter().enumerate() {
        let u = s.controls.get(k).or(s.controls.last());
        let (mu, cl, t) = u
            .map(|u| (u.mu_rad, u.cl, u.thrust_n))
            .unwrap_or((0.0, 0.0, 0.0));
        writeln!(
            out,
            "{},{},{},{},{},{},{},{},{},{}",
            s.t_s[k], x.v_mps, x.psi_rad, x.gamma_rad, x.h_m, x.x_m, x.y_m, mu, cl, t
        )?;
    }
    std::fs::write(path, out).with_context(|| format!("writing {}", path.display()))
}

/// Cumulative energies `[E_sun, E_T, E_wind, E_D]` at the nodes (for the figure).
#[cfg(feature = "plot")]
fn cumulative_energy(p: &CycleProblem, s: &CycleSolution) -> Vec<[f64; 4]> {
    let m = s.controls.len();
    let dt = s.tf_s / m.max(1) as f64;
    let mut acc = [0.0; 4];
    let mut out = vec![acc];
    for k in 0..m {
        let (_, e) = integrate_interval_f64(
            &p.model,
            &s.states[k],
            &s.controls[k],
            dt,
            s.substeps,
            p.sun_dir,
            p.i1_w,
        );
        let a = e.to_array();
        for i in 0..4 {
            acc[i] += a[i];
        }
        out.push(acc);
    }
    out
}

#[cfg(feature = "plot")]
fn plot(path: &std::path::Path, p: &CycleProblem, s: &CycleSolution) -> anyhow::Result<()> {
    use plotters::prelude::*;
    let err = |e: &dyn std::fmt::Display| anyhow::anyhow!("plot {}: {e}", path.display());
    let root = BitMapBackend::new(path, (1600, 1200)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(&e))?;
    let areas = root.split_evenly((2, 2));
    let m = s.controls.len();
    let xs: Vec<f64> = s.states.iter().map(|x| x.x_m).collect();
    let ys: Vec<f64> = s.states.iter().map(|x| x.y_m).collect();
    let hs: Vec<f64> = s.states.iter().map(|x| x.h_m).collect();
    let rng = |v: &[f64]| {
        let lo = v.iter().copied().fold(f64::INFINITY, f64::min);
        let hi = v.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        let pad = 0.1 * (hi - lo).max(1.0);
        (lo - pad, hi + pad)
    };
    let (x0, x1) = rng(&xs);
    let (y0, y1) = rng(&ys);
    let (_, h1) = rng(&hs);
    // (a) 3-D path with its projections, sun direction and wing normals (Fig. 14).
    {
        let mut chart = ChartBuilder::on(&areas[0])
            .caption(
                "Cycle path (paper frame: x downwind, y left, h up)",
                ("sans-serif", 22),
            )
            .margin(10)
            .build_cartesian_3d(x0..x1, 0.0..h1, y0..y1)
            .map_err(|e| err(&e))?;
        chart.with_projection(|mut pb| {
            pb.pitch = 0.5;
            pb.yaw = 0.6;
            pb.scale = 0.8;
            pb.into_matrix()
        });
        chart.configure_axes().draw().map_err(|e| err(&e))?;
        let pts: Vec<(f64, f64, f64)> = s.states.iter().map(|x| (x.x_m, x.h_m, x.y_m)).collect();
        chart
            .draw_series(LineSeries::new(pts.clone(), BLUE.stroke_width(3)))
            .map_err(|e| err(&e))?
            .label("path");
        #[allow(clippy::type_complexity)]
        let proj = |f: &dyn Fn(&(f64, f64, f64)) -> (f64, f64, f64)| -> Vec<(f64, f64, f64)> {
            pts.iter().map(f).collect()
        };
        for pr in [
            proj(&|q| (q.0, 0.0, q.2)),
            proj(&|q| (x0, q.1, q.2)),
            proj(&|q| (q.0, q.1, y1)),
        ] {
            chart
                .draw_series(LineSeries::new(pr, BLUE.mix(0.4)))
                .map_err(|e| err(&e))?;
        }
        let len = 0.15 * (x1 - x0).max(y1 - y0);
        for k in (0..m).step_by((m / 12).max(1)) {
            let x = &s.states[k];
            let n = wing_normal(x.psi_rad, x.gamma_rad, s.controls[k].mu_rad);
            chart
                .draw_series(LineSeries::new(
                    vec![
                        (x.x_m, x.h_m, x.y_m),
                        (x.x_m + len * n[0], x.h_m + len * n[2], x.y_m + len * n[1]),
                    ],
                    RED.stroke_width(2),
                ))
                .map_err(|e| err(&e))?;
            if p.i1_w > 0.0 {
                let sd = p.sun_dir;
                chart
                    .draw_series(LineSeries::new(
                        vec![
                            (x.x_m, x.h_m, x.y_m),
                            (
                                x.x_m + len * sd[0],
                                x.h_m + len * sd[2],
                                x.y_m + len * sd[1],
                            ),
                        ],
                        GREEN.stroke_width(1),
                    ))
                    .map_err(|e| err(&e))?;
            }
        }
    }
    // (b) states (Fig. 15), on an axis that holds every plotted value (gamma can pass 40 deg).
    {
        let (state_lo, state_hi) = s.states.iter().fold((-10.0f64, 30.0f64), |(lo, hi), x| {
            let vals = [
                x.v_mps,
                x.psi_rad.to_degrees() / 10.0,
                x.gamma_rad.to_degrees(),
                x.h_m,
            ];
            vals.iter()
                .filter(|v| v.is_finite())
                .fold((lo, hi), |(l, h), v| (l.min(*v - 2.0), h.max(*v + 2.0)))
        });
        let mut chart = ChartBuilder::on(&areas[1])
            .caption(
                "States: V (m/s), psi (deg/10), gamma (deg), h (m)",
                ("sans-serif", 22),
            )
            .margin(10)
            .x_label_area_size(40)
            .y_label_area_size(50)
            .build_cartesian_2d(0.0..s.tf_s, state_lo..state_hi)
            .map_err(|e| err(&e))?;
        chart
            .configure_mesh()
            .x_desc("t (s)")
            .draw()
            .map_err(|e| err(&e))?;
        #[allow(clippy::type_complexity)]
        let series: [(&str, RGBColor, Box<dyn Fn(&dynsoar::State<f64>) -> f64>); 4] = [
            ("V (m/s)", BLUE, Box::new(|x| x.v_mps)),
            (
                "psi (deg/10)",
                RED,
                Box::new(|x| x.psi_rad.to_degrees() / 10.0),
            ),
            ("gamma (deg)", GREEN, Box::new(|x| x.gamma_rad.to_degrees())),
            ("h (m)", BLACK, Box::new(|x| x.h_m)),
        ];
        for (name, col, f) in series {
            chart
                .draw_series(LineSeries::new(
                    s.states.iter().zip(&s.t_s).map(|(x, t)| (*t, f(x))),
                    col.stroke_width(2),
                ))
                .map_err(|e| err(&e))?
                .label(name)
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], col));
        }
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .draw()
            .map_err(|e| err(&e))?;
    }
    // (c) controls (Fig. 15).
    {
        let mut chart = ChartBuilder::on(&areas[2])
            .caption(
                "Controls: mu (deg/10), C_L (x10), T (N)",
                ("sans-serif", 22),
            )
            .margin(10)
            .x_label_area_size(40)
            .y_label_area_size(50)
            .build_cartesian_2d(0.0..s.tf_s, -10.0..(p.ocp.thrust_max_n.max(15.0) + 1.0))
            .map_err(|e| err(&e))?;
        chart
            .configure_mesh()
            .x_desc("t (s)")
            .draw()
            .map_err(|e| err(&e))?;
        #[allow(clippy::type_complexity)]
        let series: [(&str, RGBColor, Box<dyn Fn(&dynsoar::Control<f64>) -> f64>); 3] = [
            (
                "mu (deg/10)",
                BLUE,
                Box::new(|u| u.mu_rad.to_degrees() / 10.0),
            ),
            ("C_L x10", RED, Box::new(|u| u.cl * 10.0)),
            ("T (N)", BLACK, Box::new(|u| u.thrust_n)),
        ];
        for (name, col, f) in series {
            let pts: Vec<(f64, f64)> = s
                .controls
                .iter()
                .enumerate()
                .flat_map(|(k, u)| [(s.t_s[k], f(u)), (s.t_s[k + 1], f(u))])
                .collect();
            chart
                .draw_series(LineSeries::new(pts, col.stroke_width(2)))
                .map_err(|e| err(&e))?
                .label(name)
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], col));
        }
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .draw()
            .map_err(|e| err(&e))?;
    }
    // (d) energy components (Fig. 16).
    {
        let cum = cumulative_energy(p, s);
        let lo = cum
            .iter()
            .flat_map(|a| [a[0] - a[1], -a[3], a[2]])
            .fold(0.0f64, f64::min);
        let hi = cum
            .iter()
            .flat_map(|a| [a[0], a[1], a[2], a[0] - a[1]])
            .fold(1.0f64, f64::max);
        let mut chart = ChartBuilder::on(&areas[3])
            .caption("Energy over the cycle (J)", ("sans-serif", 22))
            .margin(10)
            .x_label_area_size(40)
            .y_label_area_size(60)
            .build_cartesian_2d(0.0..s.tf_s, (lo * 1.1)..(hi * 1.1))
            .map_err(|e| err(&e))?;
        chart
            .configure_mesh()
            .x_desc("t (s)")
            .draw()
            .map_err(|e| err(&e))?;
        #[allow(clippy::type_complexity)]
        let series: [(&str, RGBColor, fn(&[f64; 4]) -> f64); 5] = [
            ("E_sun", RGBColor(230, 160, 0), |a| a[0]),
            ("E_T", BLACK, |a| a[1]),
            ("E_wind", BLUE, |a| a[2]),
            ("-E_D", RED, |a| -a[3]),
            ("E_sp", GREEN, |a| a[0] - a[1]),
        ];
        for (name, col, f) in series {
            chart
                .draw_series(LineSeries::new(
                    cum.iter().zip(&s.t_s).map(|(a, t)| (*t, f(a))),
                    col.stroke_width(2),
                ))
                .map_err(|e| err(&e))?
                .label(name)
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], col));
        }
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .draw()
            .map_err(|e| err(&e))?;
    }
    root.present().map_err(|e| err(&e))?;
    Ok(())
}

/// Benchmark arguments.
#[derive(clap::Args, Debug)]
#[command(
    after_help = "Prints, per node count: cold single-start solve time (one thread), warm re-solve\ntime after a 0.5 m/s change of V_R, SQP iterations (all starts, fallbacks included),\nthe QP share of the time, and the cold solve's QPs (correction QPs included), Clarabel's\ntime per QP and its interior-point iterations per QP (of the returned start).\nWith --robustness N: N conditions of the robustness grid at --robustness-nodes."
)]
pub struct BenchArgs {
    /// Node counts.
    #[arg(long, value_delimiter = ',', default_value = "50,100,200")]
    pub nodes: Vec<usize>,
    /// Run the robustness grid with this many conditions instead.
    #[arg(long)]
    pub robustness: Option<usize>,
    /// Node count for the robustness grid.
    #[arg(long, default_value_t = 40)]
    pub robustness_nodes: usize,
    /// Control-smoothness penalty weight, W, for every solve (default 0: the paper's problem).
    #[arg(long, default_value_t = 0.0, value_name = "W")]
    pub smooth_w: f64,
}

/// Run `dynsoar bench optimizer`.
pub fn bench(a: BenchArgs) -> anyhow::Result<()> {
    let ac = aircraft::load_or_default(None)?;
    let env = environment::load_or_default(None)?;
    if let Some(n) = a.robustness {
        return robustness(n, a.robustness_nodes, a.smooth_w);
    }
    if !(a.smooth_w.is_finite() && (0.0..=1000.0).contains(&a.smooth_w)) {
        anyhow::bail!("--smooth-w must be within 0-1000 W (got {})", a.smooth_w);
    }
    println!("dynsoar bench optimizer: paper dusk case, paper glider (eta_sc*eta_asc = 0.16), h_min = 1 m, single start, 1 thread, smoothness penalty {} W", a.smooth_w);
    println!(
        "{:>5} {:>10} {:>6} {:>8} {:>7} {:>6} {:>7} {:>7} {:>10} {:>10} {:>6} {:>9} {:>9}",
        "M",
        "cold ms",
        "iter",
        "ms/iter",
        "QP %",
        "QPs",
        "ms/QP",
        "IPM/QP",
        "status",
        "warm ms",
        "iter",
        "status",
        "P_avg W"
    );
    for &m in &a.nodes {
        let mut ocp = dynsoar::optim::OcpSettings::for_aircraft(&ac.aircraft());
        ocp.nodes = m;
        ocp.control_rate_weight_w = a.smooth_w;
        let p = problem_from_files(&ac, &env, ocp);
        let sqp = SqpSettings {
            multistart: false,
            threads: 1,
            ..SqpSettings::default()
        };
        let cold = solve_cycle(&p, &sqp, None)?;
        let p2 = p.with_wind_scaled(
            (p.model.wind.profile.v_ref_mps() + 0.5) / p.model.wind.profile.v_ref_mps().max(1e-9),
        );
        let warm = solve_cycle(&p2, &sqp, Some(&cold))?;
        println!(
            "{:>5} {:>10.0} {:>6} {:>8.1} {:>7.1} {:>6} {:>7.2} {:>7.1} {:>10} {:>10.0} {:>6} {:>9} {:>9.2}",
            m,
            cold.solve_ms,
            cold.total_iterations(),
            cold.solve_ms / cold.total_iterations().max(1) as f64,
            100.0 * cold.qp_ms / cold.solve_ms.max(1e-9),
            cold.qps,
            cold.qp_ms / cold.qps.max(1) as f64,
            cold.qp_iterations as f64 / cold.qps.max(1) as f64,
            cold.status.as_str(),
            warm.solve_ms,
            warm.iterations,
            warm.status.as_str(),
            cold.avg_net_power_w
        );
    }
    Ok(())
}

fn robustness(n: usize, nodes: usize, smooth_w: f64) -> anyhow::Result<()> {
    use rayon::prelude::*;
    let grid = dynsoar::mission::robust::grid(n);
    let bar = indicatif::ProgressBar::new(n as u64);
    let t0 = Instant::now();
    let res: Vec<dynsoar::mission::robust::Outcome> = grid
        .par_iter()
        .map(|&(hour, vr, pexp, hmin, i1)| {
            let r = dynsoar::mission::robust::case(hour, vr, pexp, hmin, i1, nodes, smooth_w);
            bar.inc(1);
            r
        })
        .collect();
    bar.finish_and_clear();
    let ok = res.iter().filter(|r| r.converged).count();
    let first = res.iter().filter(|r| r.first_start).count();
    for r in res.iter().filter(|r| !r.converged) {
        println!("  not converged: {}", r.line);
    }
    println!(
        "robustness: {ok}/{n} converged ({:.1} %; {first}/{n} from the default start alone, before any fallback), M = {nodes}, smoothness {smooth_w} W, {:.0} s wall",
        100.0 * ok as f64 / n as f64,
        t0.elapsed().as_secs_f64()
    );
    let mut first_fail: std::collections::BTreeMap<&str, usize> = Default::default();
    for r in res.iter().filter(|r| !r.first_start) {
        if r.converged {
            println!(
                "  rescued by a fallback: {} (the default start: {})",
                r.line,
                r.first_status.map_or("error", |s| s.as_str())
            );
        }
        *first_fail
            .entry(r.first_status.map_or("error", |s| s.as_str()))
            .or_default() += 1;
    }
    if !first_fail.is_empty() {
        let list: Vec<String> = first_fail.iter().map(|(k, v)| format!("{v} {k}")).collect();
        println!("  the default start alone ended: {}", list.join(", "));
    }
    let conv: Vec<&dynsoar::mission::robust::Outcome> =
        res.iter().filter(|r| r.converged).collect();
    let mean = |f: &dyn Fn(&dynsoar::mission::robust::Outcome) -> f64| {
        conv.iter().map(|r| f(r)).sum::<f64>() / conv.len().max(1) as f64
    };
    println!(
        "  over the converged cases: mean P_avg {:.2} W, mean {:.0} SQP iterations and {:.0} ms of solve (one thread each)",
        mean(&|r| r.avg_net_power_w),
        mean(&|r| r.iterations as f64),
        mean(&|r| r.solve_ms)
    );
    Ok(())
}

/// A warning when the wind profile's near-ground floor is not below the clearance: the
/// continuation below the floor is only C1, and a jump of `d2V_w/dh2` on the active clearance
/// makes the SQP zigzag (`WindField::DEFAULT_FLOOR_M`).
pub fn floor_warning(p: &CycleProblem) -> Option<String> {
    let floor = p.model.wind.h_floor_m;
    let h_min = p.ocp.h_min_m;
    let windy = p.model.wind.profile.v_ref_mps() > 0.0;
    (windy && floor >= h_min).then(|| {
        format!(
            "wind.h_floor_m {floor} m is not below h_min {h_min} m: the profile's C1 \
             continuation meets the clearance, which can stall the optimiser; \
             set wind.h_floor_m below h_min"
        )
    })
}

/// Arguments of `dynsoar bench latency`.
#[derive(clap::Args, Debug)]
#[command(
    after_help = "Prints the wall time of the production paths on this machine:\n- the companion's planner (M = 40, clearance 2.5 m, smoothing 10 W, the shipped atlas):\n  first plan and re-plans after a change of V_R by 0.4 m/s, at several solar hours;\n- `optimize` with its defaults (M = 100, multistart, shipped atlas) at several solar hours;\n- with --day: the 24-h `day` sweep at 1 h steps (DS and no DS, forward and backward)."
)]
pub struct LatencyArgs {
    /// Solar hours of day 180 at 45 deg N.
    #[arg(long, value_delimiter = ',', default_value = "6,9,12,15,18,22")]
    pub hours: Vec<f64>,
    /// Also time the 24-h day sweep at 1 h steps (about two minutes).
    #[arg(long)]
    pub day: bool,
}

/// Run `dynsoar bench latency`.
pub fn bench_latency(a: LatencyArgs) -> anyhow::Result<()> {
    use dynsoar::physics::wind::{WindField, WindProfile};
    use dynsoar::runtime::companion::planner::{self, PlanRequest};
    let ac = aircraft::load_or_default(None)?;
    let env = environment::load_or_default(None)?;
    let median = |v: &mut Vec<f64>| {
        v.sort_by(f64::total_cmp);
        v.get(v.len() / 2).copied().unwrap_or(f64::NAN)
    };
    println!("dynsoar bench latency: paper glider, day 180, 45 deg N, paper wind (V_R 8 m/s, p 0.25, H_R 20 m)");
    println!("companion planner (M = 40, clearance 2.5 m, smoothing 10 W):");
    println!(
        "{:>6} {:>12} {:>9} {:>14} {:>9}",
        "hour", "first ms", "P W", "re-plan ms", "P W"
    );
    let mut firsts = Vec::new();
    let mut replans = Vec::new();
    for &h in &a.hours {
        let req = |v_ref: f64, warm| PlanRequest {
            aircraft: ac.clone(),
            wind: WindField::new(WindProfile::PowerLaw {
                v_ref_mps: v_ref,
                h_ref_m: 20.0,
                exponent: 0.25,
            }),
            sun: paper_sun(45.0, 180.0, h),
            attenuation: 1.0,
            h_clearance_m: 2.5,
            air_density_kg_m3: dynsoar::physics::constants::RHO_SEA_LEVEL_KG_M3,
            nodes: 40,
            control_rate_weight_w: 10.0,
            objective: Objective::AvgPower,
            max_iter: 2000,
            deadline: Instant::now() + std::time::Duration::from_secs(240),
            with_no_wind: false,
            soc: 0.8,
            warm,
            warm_no_wind: None,
            full_search: false,
        };
        let first = planner::solve(req(8.0, None));
        firsts.push(first.solve_ms);
        let p_first = first.plan.as_ref().map_or(f64::NAN, |p| p.avg_net_power_w);
        let mut line_replans = Vec::new();
        let mut p_re = f64::NAN;
        let mut warm = first.warm.clone();
        for dv in [0.4, -0.4, 0.4] {
            let v = 8.0 + dv;
            let out = planner::solve(req(v, warm.clone()));
            line_replans.push(out.solve_ms);
            replans.push(out.solve_ms);
            p_re = out.plan.as_ref().map_or(f64::NAN, |p| p.avg_net_power_w);
            if out.warm.is_some() {
                warm = out.warm;
            }
        }
        println!(
            "{:>6.1} {:>12.0} {:>+9.2} {:>14} {:>+9.2}",
            h,
            first.solve_ms,
            p_first,
            line_replans
                .iter()
                .map(|t| format!("{t:.0}"))
                .collect::<Vec<_>>()
                .join("/"),
            p_re
        );
    }
    println!(
        "companion: first plan max {:.0} ms, median {:.0} ms; re-plan median {:.0} ms, max {:.0} ms",
        firsts.iter().copied().fold(0.0, f64::max),
        median(&mut firsts.clone()),
        median(&mut replans.clone()),
        replans.iter().copied().fold(0.0, f64::max)
    );
    println!("optimize defaults (M = 100, multistart, shipped atlas):");
    let sf = solver::load_or_default(None)?;
    let mut opt = Vec::new();
    for &h in &a.hours {
        let ocp = sf.ocp_settings(&ac.aircraft());
        let mut p = problem_with_sun(
            ac.aircraft(),
            env.wind_field(),
            &paper_sun(45.0, 180.0, h),
            1.0,
            ocp,
        );
        p.model.rho_kg_m3 = env.air.rho_kg_m3;
        p.model.g_mps2 = env.air.g_mps2;
        let s = solve_cycle(&p, &sf.sqp_settings(), None)?;
        println!(
            "{:>6.1} {:>10.0} ms {:>+9.2} W  t_f {:5.1} s  {}",
            h,
            s.solve_ms,
            s.avg_net_power_w,
            s.tf_s,
            s.status.as_str()
        );
        opt.push(s.solve_ms);
    }
    println!(
        "optimize: max {:.0} ms, median {:.0} ms",
        opt.iter().copied().fold(0.0, f64::max),
        median(&mut opt.clone())
    );
    if a.day {
        use dynsoar::mission::adapter::OptimSolver;
        use dynsoar::mission::sweep::{day_sweep, times_of_day, DaySite, WarmPolicy};
        let sc = dynsoar::mission::Scenario {
            aircraft: ac.clone(),
            env: env.clone(),
            solve: dynsoar::mission::SolveSettings {
                h_min_m: Some(1.0),
                thrust_max_n: Some(30.0),
                v_min_mps: Some(7.7929),
                tf_min_s: Some(4.0),
                tf_max_s: Some(40.0),
                ..Default::default()
            },
        };
        let solver = OptimSolver::new(&sc)?;
        let site = DaySite {
            lat_deg: 45.0,
            day: 180.0,
            attenuation: env.site.attenuation,
            wind_from_rad: env.wind_field().from_rad,
        };
        let t0 = Instant::now();
        let sw = day_sweep(
            &solver,
            &site,
            &times_of_day(1.0)?,
            true,
            WarmPolicy::Neighbour,
            &|| {},
        )?;
        println!(
            "day sweep 24 h at 1 h (DS + no DS, both passes): {:.1} s, {} unconverged",
            t0.elapsed().as_secs_f64(),
            sw.unconverged()
        );
    }
    Ok(())
}

/// `--plot` in a build without the feature `plot`: refused before the solve (see [`run`]).
#[cfg(not(feature = "plot"))]
fn plot(path: &std::path::Path, _p: &CycleProblem, _s: &CycleSolution) -> anyhow::Result<()> {
    Err(dynsoar::mission::plot::PlotError::disabled(path).into())
}
