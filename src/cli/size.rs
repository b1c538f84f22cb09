//! `dynsoar size`: the minimum mass of the solar power system, eqs. 16-19 (Table 3, Fig. 20).

use crate::cli::day::{obtain_sweep, SavedSweep, SweepArgs};
use anyhow::{bail, Context};
use dynsoar::mission::budget::Sizing;
use dynsoar::mission::flags::OptimFlags;
use dynsoar::mission::plot::{self, Series};
use dynsoar::physics::battery::size_power_system;
use rayon::prelude::*;
use std::io::Write;
use std::path::PathBuf;

/// How `E_charge` is defined (printed with every result).
pub const E_CHARGE_DEFINITION: &str = "E_charge (eq. 16, mechanical-equivalent Wh) is the deepest discharge of the periodic day in steady state: the largest drop C(t1) - C(t2), t1 <= t2, of the cumulative net energy C(t) = int P_sp dt over two identical days, P_sp = E_sp / t_f of the optimal cycle interpolated linearly between the optimised times. It is the smallest battery (counted at the shaft; electrical capacity E_charge / (eta_m eta_T)) that, started full, never runs empty. When the daily net energy is negative no battery closes the loop (closed_loop = false).";

/// Arguments of `dynsoar size`.
#[derive(clap::Args, Debug)]
#[command(after_help = "Examples:\n  \
    dynsoar size                                   # day sweep, then eqs. 16-19 (DS and no DS)\n  \
    dynsoar size --thrust-caps 3,5,10,30           # the thrust-cap / propulsion-mass trade-off\n  \
    dynsoar size --e-charge-wh 48.6 --p-thrust-max-w 15.8 --json   # eq. 19 arithmetic only\n\n\
    The propulsion mass m_T of eq. 19 follows the largest thrust power flown; with thrust entering\n\
    linearly the optimum is bang-bang, so that peak sits at T_max V and is set by the thrust cap\n\
    (docs/paper-notes.md): pass --thrust-max-n or search caps with --thrust-caps.")]
pub struct Args {
    /// Eq. 19 arithmetic only: E_charge, Wh (mechanical-equivalent).
    #[arg(long, requires = "p_thrust_max_w")]
    pub e_charge_wh: Option<f64>,
    /// Eq. 19 arithmetic only: P_T_max, W.
    #[arg(long, requires = "e_charge_wh")]
    pub p_thrust_max_w: Option<f64>,
    /// Search these thrust caps T_max (N), one day sweep each, and report the trade-off.
    #[arg(long, value_delimiter = ',')]
    pub thrust_caps: Vec<f64>,
    /// Only the DS sizing (skip the no-wind comparison).
    #[arg(long)]
    pub ds_only: bool,
    /// Sweep options.
    #[command(flatten)]
    pub sweep: SweepArgs,
    /// Output directory for CSV and PNG files.
    #[arg(long, default_value = "out/size")]
    pub out: PathBuf,
    /// Optimiser and parameter-file flags.
    #[command(flatten)]
    pub flags: OptimFlags,
}

fn sizing_json(s: &Sizing) -> serde_json::Value {
    serde_json::json!({
        "closed_loop": s.closed_loop, "daily_net_wh": s.daily_net_wh,
        "e_charge_wh": s.e_charge_wh, "m_bat_kg": s.m_bat_kg, "m_t_kg": s.m_t_kg,
        "m_sp_kg": s.m_sp_kg, "p_thrust_max_w": s.p_thrust_max_w,
        "battery_electrical_wh": s.battery_electrical_wh,
    })
}

fn print_sizing(label: &str, s: &Sizing) {
    println!(
        "  {label:<6} closed loop {:<5} daily net {:+8.1} Wh  E_charge {:7.1} Wh  m_bat {:6.3} kg  P_Tmax {:6.1} W  m_T {:6.3} kg  m_sp {:6.3} kg",
        s.closed_loop, s.daily_net_wh, s.e_charge_wh, s.m_bat_kg, s.p_thrust_max_w, s.m_t_kg, s.m_sp_kg
    );
    if !s.closed_loop {
        println!(
            "         no battery closes the loop: the energy falls by {:.1} Wh every day",
            -s.daily_net_wh
        );
    }
}

/// Run `dynsoar size`.
pub fn run(a: Args) -> anyhow::Result<()> {
    let mut sc = a.flags.scenario()?;
    let ac = sc.aircraft.aircraft();
    let ps = sc.aircraft.power_system();
    let (eta_m, eta_t) = (ac.solar.eta_m, ac.solar.eta_t);
    if let (Some(e), Some(p)) = (a.e_charge_wh, a.p_thrust_max_w) {
        if !(e.is_finite() && e >= 0.0 && p.is_finite() && p >= 0.0) {
            bail!("--e-charge-wh and --p-thrust-max-w must be finite and >= 0");
        }
        let m = size_power_system(e, p, eta_m, eta_t, &ps);
        if a.flags.json {
            println!(
                "{}",
                serde_json::json!({
                    "closed_loop": true, "daily_net_wh": null, "e_charge_wh": e,
                    "m_bat_kg": m.m_bat_kg, "m_t_kg": m.m_t_kg, "m_sp_kg": m.m_sp_kg,
                    "p_thrust_max_w": p, "eta_m": eta_m, "eta_t": eta_t, "power_system": ps,
                    "mode": "arithmetic",
                })
            );
        } else {
            println!("eqs. 18-19 with eta_m = {eta_m}, eta_T = {eta_t}, kappa_bat = {} Wh/kg, xi_T = {}, sigma_T = {} W/kg, m_sp0 = {} kg",
                ps.kappa_bat_wh_per_kg, ps.xi_t, ps.sigma_t_w_per_kg, ps.m_sp0_kg);
            println!("  E_charge {e} Wh  -> m_bat {:.3} kg", m.m_bat_kg);
            println!("  P_T_max  {p} W   -> m_T   {:.3} kg", m.m_t_kg);
            println!("  m_sp = m_sp0 + m_bat + m_T = {:.3} kg", m.m_sp_kg);
        }
        return Ok(());
    }
    if a.thrust_caps
        .iter()
        .any(|c| !(c.is_finite() && *c > 0.0 && *c <= 1000.0))
    {
        bail!("--thrust-caps must be in (0, 1000] N");
    }
    std::fs::create_dir_all(&a.out)
        .with_context(|| format!("cannot create {}", a.out.display()))?;
    let mut tradeoff: Vec<(f64, SavedSweep, Sizing)> = Vec::new();
    if !a.thrust_caps.is_empty() {
        let res: Vec<anyhow::Result<(f64, SavedSweep, Sizing)>> = a
            .thrust_caps
            .par_iter()
            .map(|&cap| {
                let mut s = sc.clone();
                s.solve.thrust_max_n = Some(cap);
                let sw = obtain_sweep(&mut s, &a.sweep, false)?;
                let z = sw.sweep.sizing(true, eta_m, eta_t, &ps)?;
                Ok((cap, sw, z))
            })
            .collect();
        for r in res {
            tradeoff.push(r?);
        }
        let csv = a.out.join("thrust_tradeoff.csv");
        let mut f = std::io::BufWriter::new(std::fs::File::create(&csv)?);
        writeln!(f, "thrust_max_n,p_thrust_max_w,m_t_kg,daily_net_wh,e_charge_wh,m_bat_kg,m_sp_kg,closed_loop")?;
        for (c, _, z) in &tradeoff {
            writeln!(
                f,
                "{c},{:.3},{:.4},{:.3},{:.3},{:.4},{:.4},{}",
                z.p_thrust_max_w,
                z.m_t_kg,
                z.daily_net_wh,
                z.e_charge_wh,
                z.m_bat_kg,
                z.m_sp_kg,
                z.closed_loop
            )?;
        }
        drop(f);
        plot::figure(plot::lines(
            &a.out.join("thrust_tradeoff.png"),
            "solar-power-system mass vs thrust cap (DS)",
            "thrust cap T_max (N)",
            "kg",
            &[
                Series::new(
                    "m_sp",
                    tradeoff.iter().map(|(c, _, z)| (*c, z.m_sp_kg)).collect(),
                ),
                Series::new(
                    "m_bat",
                    tradeoff.iter().map(|(c, _, z)| (*c, z.m_bat_kg)).collect(),
                ),
                Series::new(
                    "m_T",
                    tradeoff.iter().map(|(c, _, z)| (*c, z.m_t_kg)).collect(),
                ),
            ],
        ))?;
    }
    // The DS result: the best closed-loop cap of the search, or one sweep at the given cap.
    let (ds_sweep, ds) = if tradeoff.is_empty() {
        let sw = obtain_sweep(&mut sc, &a.sweep, !a.ds_only)?;
        let z = sw.sweep.sizing(true, eta_m, eta_t, &ps)?;
        (sw, z)
    } else {
        let best = tradeoff
            .iter()
            .filter(|t| t.2.closed_loop)
            .min_by(|x, y| x.2.m_sp_kg.total_cmp(&y.2.m_sp_kg))
            .or_else(|| {
                tradeoff
                    .iter()
                    .max_by(|x, y| x.2.daily_net_wh.total_cmp(&y.2.daily_net_wh))
            });
        match best {
            Some((_, sw, z)) => (sw.clone(), *z),
            None => bail!("no thrust cap was solved"),
        }
    };
    let no_ds = if a.ds_only {
        None
    } else if ds_sweep.sweep.points.iter().all(|p| p.no_ds.is_some()) {
        Some(ds_sweep.sweep.sizing(false, eta_m, eta_t, &ps)?)
    } else {
        let mut s = sc.clone();
        s.solve = ds_sweep.solve.clone();
        let sw = obtain_sweep(&mut s, &a.sweep, true)?;
        Some(sw.sweep.sizing(false, eta_m, eta_t, &ps)?)
    };
    // Fig. 20: the energy of the solar power system over 72 h from 0:00 without mass limits.
    let mut series = vec![Series::new(
        "DS",
        ds_sweep.sweep.table(true)?.cumulative_wh(0.0, 72.0, 0.25),
    )];
    if no_ds.is_some() && ds_sweep.sweep.points.iter().all(|p| p.no_ds.is_some()) {
        series.push(Series::new(
            "no_DS",
            ds_sweep.sweep.table(false)?.cumulative_wh(0.0, 72.0, 0.25),
        ));
    }
    let png = a.out.join("size_energy_72h.png");
    let drawn = plot::figure(plot::lines(
        &png,
        &format!(
            "energy of the solar power system, 72 h from 0:00, no mass limit (nd = {})",
            ds_sweep.sweep.site.day
        ),
        "time (h)",
        "cumulative net energy (mechanical-equivalent Wh)",
        &series,
    ))?;
    let files: Vec<String> = if drawn {
        vec![png.display().to_string()]
    } else {
        Vec::new()
    };
    if a.flags.json {
        let mut o = sizing_json(&ds);
        if let Some(obj) = o.as_object_mut() {
            obj.insert(
                "no_ds".into(),
                no_ds
                    .as_ref()
                    .map(sizing_json)
                    .unwrap_or(serde_json::Value::Null),
            );
            obj.insert("e_charge_definition".into(), E_CHARGE_DEFINITION.into());
            obj.insert("aircraft".into(), ds_sweep.aircraft.clone().into());
            obj.insert("eta_sc_eta_asc".into(), ds_sweep.eta_sc_eta_asc.into());
            obj.insert("environment".into(), ds_sweep.environment.clone().into());
            obj.insert("day".into(), ds_sweep.sweep.site.day.into());
            obj.insert("solve".into(), serde_json::to_value(&ds_sweep.solve)?);
            obj.insert("step_h".into(), ds_sweep.step_h.into());
            obj.insert("unconverged".into(), ds_sweep.sweep.unconverged().into());
            obj.insert(
                "thrust_tradeoff".into(),
                serde_json::Value::Array(
                    tradeoff
                        .iter()
                        .map(|(c, _, z)| {
                            let mut v = sizing_json(z);
                            if let Some(m) = v.as_object_mut() {
                                m.insert("thrust_max_n".into(), (*c).into());
                            }
                            v
                        })
                        .collect(),
                ),
            );
            obj.insert("files".into(), serde_json::json!(files));
        }
        println!("{o}");
        return Ok(());
    }
    println!(
        "minimum solar-power-system mass (eqs. 16-19), nd = {}, {} (eta_sc*eta_asc = {:.2}), {}, step {} h",
        ds_sweep.sweep.site.day, ds_sweep.aircraft, ds_sweep.eta_sc_eta_asc, ds_sweep.environment, ds_sweep.step_h
    );
    println!("  {E_CHARGE_DEFINITION}");
    print_sizing("DS", &ds);
    if let Some(n) = &no_ds {
        print_sizing("no_DS", n);
    }
    println!(
        "  paper Table 3: DS 48.6 Wh, 0.355 + 0.104 + 0.2 = 0.659 kg; no_DS 1066.36 Wh, 8.467 kg"
    );
    if !tradeoff.is_empty() {
        println!("  thrust-cap trade-off (DS):");
        println!("    T_max_N  P_Tmax_W   m_T_kg  E_charge_Wh  m_bat_kg  m_sp_kg  closed");
        for (c, _, z) in &tradeoff {
            println!(
                "    {c:7.1}  {:8.1}  {:7.3}  {:11.1}  {:8.3}  {:7.3}  {}",
                z.p_thrust_max_w, z.m_t_kg, z.e_charge_wh, z.m_bat_kg, z.m_sp_kg, z.closed_loop
            );
        }
    }
    for f in &files {
        println!("  wrote {f}");
    }
    Ok(())
}
