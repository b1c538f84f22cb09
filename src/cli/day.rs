//! `dynsoar day`: optimal cycles through one day with and without dynamic soaring (Fig. 17)
//! and their trajectories (Fig. 18). Also the sweep runner that `mission`, `size` and `study`
//! share.

use anyhow::{bail, Context};
use dynsoar::mission::adapter::OptimSolver;
use dynsoar::mission::flags::OptimFlags;
use dynsoar::mission::plot::{self, Series};
use dynsoar::mission::study::site_of;
use dynsoar::mission::sweep::{day_sweep, solves_per_chain, times_of_day, DaySweep, WarmPolicy};
use dynsoar::mission::{Scenario, SolveSettings};
use indicatif::{ProgressBar, ProgressStyle};
use serde::{Deserialize, Serialize};
use std::io::Write;
use std::path::{Path, PathBuf};

/// Parse a time step: `1h`, `30m`, `90min`, `0.5` (hours).
pub fn parse_step_h(s: &str) -> anyhow::Result<f64> {
    let t = s.trim().to_ascii_lowercase();
    let (num, scale) = if let Some(n) = t.strip_suffix("min") {
        (n, 1.0 / 60.0)
    } else if let Some(n) = t.strip_suffix('m') {
        (n, 1.0 / 60.0)
    } else if let Some(n) = t.strip_suffix('h') {
        (n, 1.0)
    } else {
        (t.as_str(), 1.0)
    };
    let v: f64 = num
        .trim()
        .parse()
        .with_context(|| format!("`{s}` is not a time step like 1h, 30m or 0.5"))?;
    let h = v * scale;
    if !(h.is_finite() && (0.05..=24.0).contains(&h)) {
        bail!("time step `{s}` = {h} h is outside 0.05..24 h");
    }
    Ok(h)
}

/// Sweep options shared by `day`, `mission`, `size` and `study`.
#[derive(clap::Args, Debug, Clone)]
pub struct SweepArgs {
    /// Day of the year nd (default: the environment file's day).
    #[arg(long)]
    pub day: Option<f64>,
    /// Time step of the sweep: 1h, 30m, 3h ... (cycles at 0:00, step, 2 step, ...).
    #[arg(long, default_value = "1h")]
    pub step: String,
    /// Explicit solar hours to optimise instead of the regular step (comma-separated).
    #[arg(long, value_delimiter = ',', conflicts_with = "step")]
    pub times: Vec<f64>,
    /// Multistart at every time instead of warm-starting from the neighbouring times
    /// (forward and backward through the day, the better cycle kept).
    #[arg(long)]
    pub cold: bool,
    /// Repeat a warm solve that does not converge with the multistart, keep the better.
    #[arg(long, conflicts_with = "cold")]
    pub cold_fallback: bool,
    /// Reuse a sweep saved by `dynsoar day --save FILE` instead of optimising.
    #[arg(long, value_name = "FILE")]
    pub from_sweep: Option<PathBuf>,
}

/// A sweep with what produced it (written by `--save`, read by `--from-sweep`).
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct SavedSweep {
    /// Aircraft file name.
    pub aircraft: String,
    /// `eta_sc * eta_asc` (the solar reading, docs/paper-notes.md).
    pub eta_sc_eta_asc: f64,
    /// Environment file name.
    pub environment: String,
    /// Wind profile as used.
    pub wind: dynsoar::physics::wind::WindProfile,
    /// Optimiser settings (None = optimiser default).
    pub solve: SolveSettings,
    /// Time step, h.
    pub step_h: f64,
    /// Warm-start policy.
    pub policy: WarmPolicy,
    /// The sweep.
    pub sweep: DaySweep,
    /// Wall time, s.
    pub wall_s: f64,
}

/// A progress bar for `n` cycle solves (hidden when stderr is not a terminal).
pub fn progress(n: u64, what: &str) -> ProgressBar {
    let pb = ProgressBar::new(n);
    if let Ok(st) = ProgressStyle::with_template(
        "{msg} [{elapsed_precise}] {bar:40.cyan/blue} {pos}/{len} cycles (eta {eta})",
    ) {
        pb.set_style(st);
    }
    pb.set_message(what.to_string());
    pb
}

/// Run the sweep of a scenario (or load it), with a progress bar.
pub fn obtain_sweep(
    sc: &mut Scenario,
    a: &SweepArgs,
    with_no_ds: bool,
) -> anyhow::Result<SavedSweep> {
    if let Some(p) = &a.from_sweep {
        let text =
            std::fs::read_to_string(p).with_context(|| format!("cannot read {}", p.display()))?;
        let s: SavedSweep = serde_json::from_str(&text).with_context(|| {
            format!(
                "{} is not a sweep saved by `dynsoar day --save`",
                p.display()
            )
        })?;
        if with_no_ds && s.sweep.points.iter().any(|p| p.no_ds.is_none()) {
            bail!(
                "{} has no no-DS cycles; re-run `dynsoar day` without --ds-only",
                p.display()
            );
        }
        return Ok(s);
    }
    if let Some(d) = a.day {
        if !(0.0..=366.0).contains(&d) {
            bail!("--day {d} is outside 0..366");
        }
        sc.env.site.day = d;
    }
    let step_h = parse_step_h(&a.step)?;
    let times = if a.times.is_empty() {
        times_of_day(step_h)?
    } else {
        let mut t = a.times.clone();
        if t.iter()
            .any(|h| !(h.is_finite() && (0.0..24.0).contains(h)))
        {
            bail!("--times must be solar hours in [0, 24)");
        }
        t.sort_by(f64::total_cmp);
        t.dedup();
        t
    };
    let policy = if a.cold {
        WarmPolicy::Cold
    } else if a.cold_fallback {
        WarmPolicy::NeighbourFallback
    } else {
        WarmPolicy::Neighbour
    };
    let solver = OptimSolver::new(sc)?;
    let n = (solves_per_chain(times.len(), policy) * if with_no_ds { 2 } else { 1 }) as u64;
    let pb = progress(n, &format!("day {} sweep", sc.env.site.day));
    let t0 = std::time::Instant::now();
    let sweep = day_sweep(&solver, &site_of(sc), &times, with_no_ds, policy, &|| {
        pb.inc(1)
    });
    pb.finish_and_clear();
    let sweep = sweep?;
    Ok(SavedSweep {
        aircraft: sc.aircraft.name.clone(),
        eta_sc_eta_asc: sc.aircraft.solar.eta_sc * sc.aircraft.solar.eta_asc,
        environment: sc.env.name.clone(),
        wind: sc.env.wind_field().profile,
        solve: sc.solve.clone(),
        step_h,
        policy,
        sweep,
        wall_s: t0.elapsed().as_secs_f64(),
    })
}

/// Arguments of `dynsoar day`.
#[derive(clap::Args, Debug)]
#[command(after_help = "Examples:\n  \
    dynsoar day --day 180 --step 1h\n  \
    dynsoar day --day 180 --step 3h --nodes 40 --save out/day/sweep.json --json\n\n\
    Per time: cycle averages over the optimal cycle of P_sun, P_wind, P_need = P_D (eq. 17), P_T,\n\
    P_bat = P_need - P_sun - P_wind (eq. 17; = P_T - P_sun for a closed cycle, positive = battery\n\
    discharging) with DS and P_bat2 without wind, plus t_f, the height and speed ranges and the\n\
    peak thrust power. Powers are mechanical-equivalent (P_sun includes eta_m eta_T, eq. 5).")]
pub struct Args {
    /// Sweep options.
    #[command(flatten)]
    pub sweep: SweepArgs,
    /// Only the DS cycles (skip the no-wind comparison).
    #[arg(long)]
    pub ds_only: bool,
    /// Solar hours whose cycles are drawn in the trajectory plot (Fig. 18).
    #[arg(long, value_delimiter = ',', default_value = "6,9,15,18")]
    pub traj_hours: Vec<f64>,
    /// Save the sweep as JSON (reusable with --from-sweep).
    #[arg(long, value_name = "FILE")]
    pub save: Option<PathBuf>,
    /// Output directory for CSV and PNG files.
    #[arg(long, default_value = "out/day")]
    pub out: PathBuf,
    /// Optimiser and parameter-file flags.
    #[command(flatten)]
    pub flags: OptimFlags,
}

/// One row of the `day` table.
#[derive(Debug, Clone, Serialize)]
pub struct DayRow {
    /// Solar time, h.
    pub solar_time_h: f64,
    /// Sun elevation, deg.
    pub sun_elevation_deg: f64,
    /// `P_sun`, W.
    pub p_sun_w: f64,
    /// `P_wind`, W.
    pub p_wind_w: f64,
    /// `P_need = P_D`, W.
    pub p_need_w: f64,
    /// `P_T`, W.
    pub p_t_w: f64,
    /// `P_bat` with DS, W (eq. 17; positive discharges).
    pub p_bat_w: f64,
    /// `P_bat2` without wind, W.
    pub p_bat2_w: Option<f64>,
    /// `P_sun` without wind, W.
    pub p_sun_no_ds_w: Option<f64>,
    /// `P_T` without wind, W.
    pub p_t_no_ds_w: Option<f64>,
    /// `t_f`, s.
    pub tf_s: f64,
    /// Height range, m.
    pub h_min_m: f64,
    /// Height range, m.
    pub h_max_m: f64,
    /// Speed range, m/s.
    pub v_min_mps: f64,
    /// Speed range, m/s.
    pub v_max_mps: f64,
    /// Peak thrust power, W.
    pub p_thrust_max_w: f64,
    /// Turn sense.
    pub turn_sign: f64,
    /// DS converged.
    pub converged: bool,
    /// No-DS converged.
    pub no_ds_converged: Option<bool>,
    /// Eq. 15 residual `E_wind - E_D + E_T` of the DS cycle, J.
    pub mech_residual_j: f64,
}

/// The rows of a sweep.
pub fn rows(s: &DaySweep) -> Vec<DayRow> {
    s.points
        .iter()
        .map(|p| {
            let (h0, h1) = p.ds.h_range_m();
            let (v0, v1) = p.ds.v_range_mps();
            DayRow {
                solar_time_h: p.solar_time_h,
                sun_elevation_deg: p.sun_elevation_deg,
                p_sun_w: p.ds.p_sun_w(),
                p_wind_w: p.ds.p_wind_w(),
                p_need_w: p.ds.p_need_w(),
                p_t_w: p.ds.p_thrust_w(),
                p_bat_w: p.ds.p_bat_w(),
                p_bat2_w: p.no_ds.as_ref().map(|c| c.p_bat_w()),
                p_sun_no_ds_w: p.no_ds.as_ref().map(|c| c.p_sun_w()),
                p_t_no_ds_w: p.no_ds.as_ref().map(|c| c.p_thrust_w()),
                tf_s: p.ds.tf_s,
                h_min_m: h0,
                h_max_m: h1,
                v_min_mps: v0,
                v_max_mps: v1,
                p_thrust_max_w: p.ds.p_thrust_max_w,
                turn_sign: p.ds.turn_sign,
                converged: p.ds.converged,
                no_ds_converged: p.no_ds.as_ref().map(|c| c.converged),
                mech_residual_j: p.ds.mechanical_residual_j(),
            }
        })
        .collect()
}

fn opt(v: Option<f64>) -> String {
    v.map(|x| format!("{x:.3}")).unwrap_or_default()
}

fn write_csv(path: &Path, rows: &[DayRow]) -> anyhow::Result<()> {
    let mut f = std::io::BufWriter::new(
        std::fs::File::create(path).with_context(|| format!("cannot create {}", path.display()))?,
    );
    writeln!(f, "solar_time_h,sun_elevation_deg,p_sun_w,p_wind_w,p_need_w,p_t_w,p_bat_w,p_bat2_w,tf_s,h_min_m,h_max_m,v_min_mps,v_max_mps,p_thrust_max_w,turn_sign,converged,no_ds_converged,mech_residual_j")?;
    for r in rows {
        writeln!(
            f,
            "{},{:.3},{:.4},{:.4},{:.4},{:.4},{:.4},{},{:.3},{:.3},{:.3},{:.3},{:.3},{:.3},{},{},{},{:.4}",
            r.solar_time_h,
            r.sun_elevation_deg,
            r.p_sun_w,
            r.p_wind_w,
            r.p_need_w,
            r.p_t_w,
            r.p_bat_w,
            opt(r.p_bat2_w),
            r.tf_s,
            r.h_min_m,
            r.h_max_m,
            r.v_min_mps,
            r.v_max_mps,
            r.p_thrust_max_w,
            r.turn_sign,
            r.converged,
            r.no_ds_converged.map(|b| b.to_string()).unwrap_or_default(),
            r.mech_residual_j
        )?;
    }
    Ok(())
}

/// Fig. 17: the cycle-average powers through the day.
pub fn plot_day(path: &Path, s: &SavedSweep, rows: &[DayRow]) -> Result<(), plot::PlotError> {
    let series = |f: &dyn Fn(&DayRow) -> Option<f64>| -> Vec<(f64, f64)> {
        rows.iter()
            .filter_map(|r| f(r).map(|v| (r.solar_time_h, v)))
            .collect()
    };
    let mut all = vec![
        Series::new("P_sun", series(&|r| Some(r.p_sun_w))),
        Series::new("P_wind", series(&|r| Some(r.p_wind_w))),
        Series::new("P_need = P_D", series(&|r| Some(r.p_need_w))),
        Series::new("P_T", series(&|r| Some(r.p_t_w))),
        Series::new("P_bat (DS)", series(&|r| Some(r.p_bat_w))),
    ];
    if rows.iter().any(|r| r.p_bat2_w.is_some()) {
        all.push(Series::new("P_bat2 (no DS)", series(&|r| r.p_bat2_w)));
    }
    plot::lines(
        path,
        &format!(
            "cycle-average powers, nd = {}, {} (eta_sc*eta_asc = {:.2})",
            s.sweep.site.day, s.aircraft, s.eta_sc_eta_asc
        ),
        "local solar time (h)",
        "W (mechanical-equivalent)",
        &all,
    )
}

/// Run `dynsoar day`.
pub fn run(a: Args) -> anyhow::Result<()> {
    let mut sc = a.flags.scenario()?;
    let saved = obtain_sweep(&mut sc, &a.sweep, !a.ds_only)?;
    std::fs::create_dir_all(&a.out)
        .with_context(|| format!("cannot create {}", a.out.display()))?;
    let rs = rows(&saved.sweep);
    let csv = a.out.join("day.csv");
    write_csv(&csv, &rs)?;
    let png = a.out.join("day_powers.png");
    let mut files = vec![csv.display().to_string()];
    if plot::figure(plot_day(&png, &saved, &rs))? {
        files.push(png.display().to_string());
    }
    let cycles: Vec<(String, Vec<dynsoar::mission::cycle::TrajPoint>)> = a
        .traj_hours
        .iter()
        .filter_map(|&h| {
            saved
                .sweep
                .points
                .iter()
                .min_by(|p, q| {
                    (p.solar_time_h - h)
                        .abs()
                        .total_cmp(&(q.solar_time_h - h).abs())
                })
                .map(|p| (format!("{:.1} h", p.solar_time_h), p.ds.trajectory.clone()))
        })
        .collect();
    let traj = a.out.join("day_trajectories.png");
    if plot::figure(plot::trajectories(
        &traj,
        "optimal DS cycles (x downwind, y left, h up; m)",
        &cycles,
    ))? {
        files.push(traj.display().to_string());
    }
    if let Some(p) = &a.save {
        if let Some(d) = p.parent() {
            if !d.as_os_str().is_empty() {
                std::fs::create_dir_all(d)?;
            }
        }
        std::fs::write(p, serde_json::to_string(&saved)?)
            .with_context(|| format!("cannot write {}", p.display()))?;
    }
    if a.flags.json {
        println!(
            "{}",
            serde_json::json!({
                "aircraft": saved.aircraft, "eta_sc_eta_asc": saved.eta_sc_eta_asc,
                "environment": saved.environment, "day": saved.sweep.site.day,
                "solve": saved.solve, "step_h": saved.step_h, "policy": saved.policy,
                "unconverged": saved.sweep.unconverged(), "wall_s": saved.wall_s,
                "rows": rs, "files": files,
            })
        );
        return Ok(());
    }
    println!(
        "day {} at {} deg N, {} (eta_sc*eta_asc = {:.2}), {}; step {} h, {:?} warm start, {:.1} s",
        saved.sweep.site.day,
        saved.sweep.site.lat_deg,
        saved.aircraft,
        saved.eta_sc_eta_asc,
        saved.environment,
        saved.step_h,
        saved.policy,
        saved.wall_s
    );
    println!("  cycle averages, W (mechanical-equivalent); P_bat > 0 discharges the battery");
    println!("  time   elev   P_sun  P_wind  P_need     P_T   P_bat  P_bat2   t_f    h range     V range   P_Tmax  conv");
    for r in &rs {
        println!(
            "  {:5.2} {:6.1} {:7.2} {:7.2} {:7.2} {:7.2} {:7.2} {:>7} {:5.1} {:5.1}-{:<5.1} {:5.1}-{:<5.1} {:7.1}  {}",
            r.solar_time_h,
            r.sun_elevation_deg,
            r.p_sun_w,
            r.p_wind_w,
            r.p_need_w,
            r.p_t_w,
            r.p_bat_w,
            r.p_bat2_w.map(|v| format!("{v:.2}")).unwrap_or_else(|| "-".into()),
            r.tf_s,
            r.h_min_m,
            r.h_max_m,
            r.v_min_mps,
            r.v_max_mps,
            r.p_thrust_max_w,
            match (r.converged, r.no_ds_converged) {
                (true, Some(true)) | (true, None) => "yes",
                _ => "NO",
            }
        );
    }
    println!("  wrote {}", files.join(", "));
    if let Some(p) = &a.save {
        println!("  saved the sweep to {}", p.display());
    }
    Ok(())
}
