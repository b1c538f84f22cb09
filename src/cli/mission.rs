//! `dynsoar mission`: the battery energy over a multi-day flight with the day's optimal
//! cycles, with and without dynamic soaring (section 4.3.1, Fig. 19).

use crate::cli::day::{obtain_sweep, SweepArgs};
use crate::cli::sun::parse_hours;
use anyhow::{bail, Context};
use dynsoar::mission::budget::{integrate_mission, MissionRun, MissionSettings};
use dynsoar::mission::flags::OptimFlags;
use dynsoar::mission::plot::{self, Series};
use std::io::Write;
use std::path::PathBuf;

/// Arguments of `dynsoar mission`.
#[derive(clap::Args, Debug)]
#[command(after_help = "Examples:\n  \
    dynsoar mission --hours 72 --start 00:00 --battery-wh 597\n  \
    dynsoar mission --from-sweep out/day/sweep.json --json\n\n\
    The battery stores electrical energy E_e; between the optimised times the cycle-average net\n\
    power P_sp = E_sp / t_f (mechanical-equivalent, eq. 8) is interpolated linearly and\n\
    dE_e/dt = P_sp / (eta_m eta_T) (eq. 16). The battery saturates when full (the excess is\n\
    spilled) and at empty; exhausted_at_h is the first time it is empty. Every day repeats the\n\
    swept day (the paper's 72-h runs at nd = 180).")]
pub struct Args {
    /// Duration, h.
    #[arg(long, default_value_t = 72.0)]
    pub hours: f64,
    /// Local solar time at the start, HH:MM.
    #[arg(long, default_value = "00:00")]
    pub start: String,
    /// Battery capacity, electrical Wh (default: the aircraft file's battery_wh, 597 Wh).
    #[arg(long)]
    pub battery_wh: Option<f64>,
    /// State of charge at the start, 0..1.
    #[arg(long, default_value_t = 1.0)]
    pub soc0: f64,
    /// Sweep options.
    #[command(flatten)]
    pub sweep: SweepArgs,
    /// Output directory for CSV and PNG files.
    #[arg(long, default_value = "out/mission")]
    pub out: PathBuf,
    /// Optimiser and parameter-file flags.
    #[command(flatten)]
    pub flags: OptimFlags,
}

/// Run `dynsoar mission`.
pub fn run(a: Args) -> anyhow::Result<()> {
    if !(a.hours.is_finite() && a.hours > 0.0 && a.hours <= 24.0 * 365.0) {
        bail!("--hours {} is outside (0, 8760]", a.hours);
    }
    if !(a.soc0.is_finite() && (0.0..=1.0).contains(&a.soc0)) {
        bail!("--soc0 {} is outside 0..1", a.soc0);
    }
    let start_h = parse_hours(&a.start)?;
    let mut sc = a.flags.scenario()?;
    let battery_wh = a.battery_wh.unwrap_or(sc.aircraft.power_system.battery_wh);
    if !(battery_wh.is_finite() && (0.0..=1e6).contains(&battery_wh)) {
        bail!("--battery-wh {battery_wh} is outside 0..1e6");
    }
    let saved = obtain_sweep(&mut sc, &a.sweep, true)?;
    let ac = sc.aircraft.aircraft();
    let settings = MissionSettings {
        hours: a.hours,
        start_h,
        battery_wh,
        soc0: a.soc0,
        dt_h: 1.0 / 60.0,
        eta_m: ac.solar.eta_m,
        eta_t: ac.solar.eta_t,
    };
    let ds = integrate_mission(&saved.sweep.table(true)?, &settings)?;
    let no_ds = integrate_mission(&saved.sweep.table(false)?, &settings)?;
    std::fs::create_dir_all(&a.out)
        .with_context(|| format!("cannot create {}", a.out.display()))?;
    let csv = a.out.join("mission.csv");
    {
        let mut f = std::io::BufWriter::new(
            std::fs::File::create(&csv)
                .with_context(|| format!("cannot create {}", csv.display()))?,
        );
        writeln!(
            f,
            "t_h,solar_time_h,ds_energy_wh,ds_p_sp_w,no_ds_energy_wh,no_ds_p_sp_w"
        )?;
        for (d, n) in ds.hourly.iter().zip(&no_ds.hourly) {
            writeln!(
                f,
                "{:.3},{:.3},{:.3},{:.3},{:.3},{:.3}",
                d.t_h, d.solar_time_h, d.energy_wh, d.p_sp_w, n.energy_wh, n.p_sp_w
            )?;
        }
    }
    let png = a.out.join("mission_energy.png");
    let series = |r: &MissionRun| r.hourly.iter().map(|s| (s.t_h, s.energy_wh)).collect();
    let drawn = plot::figure(plot::lines(
        &png,
        &format!(
            "battery energy, {battery_wh} Wh, start {} h, nd = {} ({}, eta_sc*eta_asc = {:.2})",
            a.start, saved.sweep.site.day, saved.aircraft, saved.eta_sc_eta_asc
        ),
        "time since start (h)",
        "stored energy (electrical Wh)",
        &[
            Series::new("DS", series(&ds)),
            Series::new("no_DS", series(&no_ds)),
        ],
    ))?;
    let hourly: Vec<serde_json::Value> = ds
        .hourly
        .iter()
        .zip(&no_ds.hourly)
        .map(|(d, n)| {
            serde_json::json!({
                "t_h": d.t_h, "solar_time_h": d.solar_time_h,
                "energy_wh": d.energy_wh, "p_sp_w": d.p_sp_w,
                "no_ds_energy_wh": n.energy_wh, "no_ds_p_sp_w": n.p_sp_w,
            })
        })
        .collect();
    let mut files = vec![csv.display().to_string()];
    if drawn {
        files.push(png.display().to_string());
    }
    if a.flags.json {
        println!(
            "{}",
            serde_json::json!({
                "exhausted_at_h": ds.exhausted_at_h,
                "no_ds_exhausted_at_h": no_ds.exhausted_at_h,
                "battery_wh": battery_wh, "hours": a.hours, "start_solar_time_h": start_h,
                "soc0": a.soc0, "day": saved.sweep.site.day,
                "aircraft": saved.aircraft, "eta_sc_eta_asc": saved.eta_sc_eta_asc,
                "environment": saved.environment, "solve": saved.solve, "step_h": saved.step_h,
                "unconverged": saved.sweep.unconverged(),
                "ds": { "exhausted_at_h": ds.exhausted_at_h, "spilled_wh": ds.spilled_wh,
                        "min_energy_wh": ds.min_energy_wh,
                        "daily_net_wh": saved.sweep.table(true)?.daily_net_wh() },
                "no_ds": { "exhausted_at_h": no_ds.exhausted_at_h, "spilled_wh": no_ds.spilled_wh,
                        "min_energy_wh": no_ds.min_energy_wh,
                        "daily_net_wh": saved.sweep.table(false)?.daily_net_wh() },
                "hourly": hourly, "files": files,
            })
        );
        return Ok(());
    }
    let fmt = |r: &MissionRun| match r.exhausted_at_h {
        Some(t) => format!("exhausted after {t:.1} h"),
        None => format!("lasts {} h (lowest {:.1} Wh)", a.hours, r.min_energy_wh),
    };
    println!(
        "{} h from solar time {} with a {battery_wh} Wh battery (soc0 {}), nd = {}, {} (eta_sc*eta_asc = {:.2})",
        a.hours, a.start, a.soc0, saved.sweep.site.day, saved.aircraft, saved.eta_sc_eta_asc
    );
    println!(
        "  DS:    {}; daily net {:+.1} Wh (mechanical-equivalent)",
        fmt(&ds),
        saved.sweep.table(true)?.daily_net_wh()
    );
    println!(
        "  no_DS: {}; daily net {:+.1} Wh (mechanical-equivalent)",
        fmt(&no_ds),
        saved.sweep.table(false)?.daily_net_wh()
    );
    println!("  paper (section 4.3.1): 597 Wh lasts 72 h with DS, exhausted after 26 h without");
    println!("    t_h   DS_Wh  noDS_Wh");
    for (d, n) in ds.hourly.iter().zip(&no_ds.hourly).step_by(3) {
        println!("  {:5.1} {:7.1} {:8.1}", d.t_h, d.energy_wh, n.energy_wh);
    }
    println!("  wrote {}", files.join(", "));
    Ok(())
}
