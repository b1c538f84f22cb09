//! `dynsoar study`: Tables 3-6 of the paper in one run (cases in parallel), with the paper's
//! numbers beside ours, CSV/JSON, and the plots of Figs. 21-23; `dynsoar bench mission`.

use crate::cli::day::{parse_step_h, progress};
use anyhow::Context;
use dynsoar::mission::adapter::OptimSolver;
use dynsoar::mission::budget::{integrate_mission, MissionSettings, Sizing};
use dynsoar::mission::flags::OptimFlags;
use dynsoar::mission::plot::{self, Series};
use dynsoar::mission::study::{run_study, site_of, CaseResult, PaperRow, CASES};
use dynsoar::mission::sweep::{day_sweep, solves_per_chain, times_of_day, WarmPolicy};
use dynsoar::mission::Scenario;
use std::io::Write;
use std::path::{Path, PathBuf};

/// Arguments of `dynsoar study`.
#[derive(clap::Args, Debug)]
#[command(after_help = "Examples:\n  \
    dynsoar study                       # all 8 cases at a 2-h step\n  \
    dynsoar study --step 1h --json > study.json\n  \
    dynsoar study --aircraft params/aircraft/paper_glider_i1_553.toml --out out/study_i1\n\n\
    Cases: DS and no_DS at p = 0.25, V_R = 8 m/s, nd = 180 (Table 3); p = 0.6, 1 (Table 4);\n\
    V_R = 5, 2 m/s (Table 5); nd = 0, 90, 270 (Table 6); 45 deg N unless the environment file\n\
    says otherwise. E_charge is the deepest steady-state discharge (see `dynsoar size --help`).")]
pub struct Args {
    /// Time step of each day sweep: 1h, 2h, 3h ...
    #[arg(long, default_value = "2h")]
    pub step: String,
    /// Multistart at every time instead of warm-starting from the neighbouring time.
    #[arg(long)]
    pub cold: bool,
    /// Output directory for CSV, JSON and PNG files.
    #[arg(long, default_value = "out/study")]
    pub out: PathBuf,
    /// Optimiser and parameter-file flags.
    #[command(flatten)]
    pub flags: OptimFlags,
}

fn policy(cold: bool) -> WarmPolicy {
    if cold {
        WarmPolicy::Cold
    } else {
        WarmPolicy::Neighbour
    }
}

/// Run every case and return the results (with a progress bar).
pub fn compute(sc: &Scenario, step_h: f64, cold: bool) -> anyhow::Result<Vec<CaseResult>> {
    let times = times_of_day(step_h)?;
    let n: usize = CASES
        .iter()
        .map(|c| {
            solves_per_chain(times.len(), policy(cold))
                * if c.paper_no_ds.is_some() { 2 } else { 1 }
        })
        .sum();
    let pb = progress(n as u64, "study");
    let r = run_study(sc, &CASES, &times, policy(cold), OptimSolver::new, &|| {
        pb.inc(1)
    });
    pb.finish_and_clear();
    Ok(r?)
}

fn row_json(ours: &Sizing, paper: &PaperRow) -> serde_json::Value {
    serde_json::json!({
        "ours": ours, "paper": paper,
    })
}

fn print_row(label: &str, ours: &Sizing, paper: &PaperRow, note: &str) {
    println!(
        "  {label:<34} {:>8.1} {:>8.1} | {:>6.3} {:>6.3} | {:>6.3} {:>6.3} | {:>6.3} {:>6.3} | {:>6.1} {:>7.1} {}{}",
        ours.e_charge_wh,
        paper.e_charge_wh,
        ours.m_bat_kg,
        paper.m_bat_kg,
        ours.m_t_kg,
        paper.m_t_kg,
        ours.m_sp_kg,
        paper.m_sp_kg,
        ours.p_thrust_max_w,
        ours.daily_net_wh,
        if ours.closed_loop { "" } else { "NOT CLOSED " },
        note
    );
}

fn write_csv(path: &Path, res: &[CaseResult]) -> anyhow::Result<()> {
    let mut f = std::io::BufWriter::new(
        std::fs::File::create(path).with_context(|| format!("cannot create {}", path.display()))?,
    );
    writeln!(f, "case,variant,tables,closed_loop,daily_net_wh,e_charge_wh,m_bat_kg,m_t_kg,m_sp_kg,p_thrust_max_w,paper_e_charge_wh,paper_m_bat_kg,paper_m_t_kg,paper_m_sp_kg,unconverged")?;
    for r in res {
        let tables: Vec<String> = r.case.tables.iter().map(|t| t.to_string()).collect();
        let mut line = |variant: &str, z: &Sizing, p: &PaperRow| {
            writeln!(
                f,
                "\"{}\",{variant},{},{},{:.3},{:.3},{:.4},{:.4},{:.4},{:.3},{},{},{},{},{}",
                r.case.label,
                tables.join("/"),
                z.closed_loop,
                z.daily_net_wh,
                z.e_charge_wh,
                z.m_bat_kg,
                z.m_t_kg,
                z.m_sp_kg,
                z.p_thrust_max_w,
                p.e_charge_wh,
                p.m_bat_kg,
                p.m_t_kg,
                p.m_sp_kg,
                r.unconverged
            )
        };
        line("DS", &r.ds, &r.case.paper_ds)?;
        if let (Some(z), Some(p)) = (&r.no_ds, &r.case.paper_no_ds) {
            line("no_DS", z, p)?;
        }
    }
    Ok(())
}

/// Figs. 21-23: battery energy of the minimum-mass system over 72 h from 0:00 (started full).
/// True when the figure was drawn ([`plot::figure`]).
fn plot_group(
    path: &Path,
    title: &str,
    res: &[&CaseResult],
    eta_m: f64,
    eta_t: f64,
) -> anyhow::Result<bool> {
    let mut series = Vec::new();
    for r in res {
        let table = r.sweep.table(true)?;
        let s = MissionSettings {
            hours: 72.0,
            start_h: 0.0,
            battery_wh: r.ds.battery_electrical_wh,
            soc0: 1.0,
            dt_h: 1.0 / 60.0,
            eta_m,
            eta_t,
        };
        let run = integrate_mission(&table, &s)?;
        series.push(Series::new(
            r.case.label,
            run.hourly.iter().map(|h| (h.t_h, h.energy_wh)).collect(),
        ));
    }
    Ok(plot::figure(plot::lines(
        path,
        title,
        "time (h)",
        "stored energy (electrical Wh)",
        &series,
    ))?)
}

/// Run `dynsoar study`.
pub fn run(a: Args) -> anyhow::Result<()> {
    let sc = a.flags.scenario()?;
    let step_h = parse_step_h(&a.step)?;
    let t0 = std::time::Instant::now();
    let res = compute(&sc, step_h, a.cold)?;
    let wall = t0.elapsed().as_secs_f64();
    std::fs::create_dir_all(&a.out)
        .with_context(|| format!("cannot create {}", a.out.display()))?;
    let csv = a.out.join("study.csv");
    write_csv(&csv, &res)?;
    let ac = sc.aircraft.aircraft();
    let (eta_m, eta_t) = (ac.solar.eta_m, ac.solar.eta_t);
    let base: Vec<&CaseResult> = res.iter().filter(|r| r.case.tables.contains(&3)).collect();
    let group =
        |t: u8| -> Vec<&CaseResult> { res.iter().filter(|r| r.case.tables.contains(&t)).collect() };
    let mut files = vec![csv.display().to_string()];
    for (t, fig, what) in [(4u8, 21, "p"), (5, 22, "V_R"), (6, 23, "nd")] {
        let p = a.out.join(format!("fig{fig}_{}.png", what.to_lowercase()));
        if plot_group(
            &p,
            &format!("minimum-mass battery over 72 h, influence of {what} (Table {t})"),
            &group(t),
            eta_m,
            eta_t,
        )? {
            files.push(p.display().to_string());
        }
    }
    let json = serde_json::json!({
        "aircraft": sc.aircraft.name, "eta_sc_eta_asc": sc.aircraft.solar.eta_sc * sc.aircraft.solar.eta_asc,
        "environment": sc.env.name, "solve": sc.solve, "step_h": step_h, "cold": a.cold, "wall_s": wall,
        "e_charge_definition": crate::cli::size::E_CHARGE_DEFINITION,
        "cases": res.iter().map(|r| serde_json::json!({
            "label": r.case.label, "tables": r.case.tables, "variation": r.case.variation,
            "ds": row_json(&r.ds, &r.case.paper_ds),
            "no_ds": match (&r.no_ds, &r.case.paper_no_ds) { (Some(z), Some(p)) => row_json(z, p), _ => serde_json::Value::Null },
            "paper_note": r.case.paper_note, "unconverged": r.unconverged, "wall_s": r.wall_s,
        })).collect::<Vec<_>>(),
        "files": files,
    });
    let jpath = a.out.join("study.json");
    std::fs::write(&jpath, serde_json::to_string_pretty(&json)?)
        .with_context(|| format!("cannot write {}", jpath.display()))?;
    if a.flags.json {
        println!("{json}");
        return Ok(());
    }
    println!(
        "study: {} (eta_sc*eta_asc = {:.2}), {}, step {step_h} h, {} warm start, {:.1} s",
        sc.aircraft.name,
        sc.aircraft.solar.eta_sc * sc.aircraft.solar.eta_asc,
        sc.env.name,
        if a.cold { "no" } else { "neighbour" },
        wall
    );
    let header = || {
        println!(
            "  {:<34} {:>8} {:>8} | {:>6} {:>6} | {:>6} {:>6} | {:>6} {:>6} | {:>6} {:>7}",
            "case",
            "E_ch Wh",
            "paper",
            "m_bat",
            "paper",
            "m_T",
            "paper",
            "m_sp",
            "paper",
            "P_Tmax",
            "net Wh"
        );
    };
    println!("Table 3 (DS vs no_DS)");
    header();
    for r in &base {
        print_row("DS", &r.ds, &r.case.paper_ds, "");
        if let (Some(z), Some(p)) = (&r.no_ds, &r.case.paper_no_ds) {
            print_row("no_DS", z, p, "");
        }
    }
    for (t, name) in [(4u8, "p"), (5, "V_R"), (6, "nd")] {
        println!("Table {t} (influence of {name})");
        header();
        for r in group(t) {
            print_row(r.case.label, &r.ds, &r.case.paper_ds, r.case.paper_note);
        }
    }
    let unconv: usize = res.iter().map(|r| r.unconverged).sum();
    if unconv > 0 {
        println!("  warning: {unconv} cycles did not converge (best iterate used)");
    }
    println!("  wrote {}, {}", files.join(", "), jpath.display());
    Ok(())
}

/// Benchmark arguments of `dynsoar bench mission`.
#[derive(clap::Args, Debug)]
pub struct BenchArgs {
    /// Step of the full 24-h sweep.
    #[arg(long, default_value = "1h")]
    pub sweep_step: String,
    /// Step of the study's sweeps.
    #[arg(long, default_value = "2h")]
    pub study_step: String,
    /// Skip the study (only the 24-h sweep).
    #[arg(long)]
    pub no_study: bool,
    /// Optimiser and parameter-file flags.
    #[command(flatten)]
    pub flags: Box<OptimFlags>,
}

/// Run `dynsoar bench mission`: wall time of the full 24-h sweep (DS + no DS) and the study.
pub fn bench(a: BenchArgs) -> anyhow::Result<()> {
    let sc = a.flags.scenario()?;
    let step = parse_step_h(&a.sweep_step)?;
    let times = times_of_day(step)?;
    let solver = OptimSolver::new(&sc)?;
    let pb = progress(
        2 * solves_per_chain(times.len(), WarmPolicy::Neighbour) as u64,
        "24-h sweep",
    );
    let t0 = std::time::Instant::now();
    let sw = day_sweep(
        &solver,
        &site_of(&sc),
        &times,
        true,
        WarmPolicy::Neighbour,
        &|| pb.inc(1),
    );
    pb.finish_and_clear();
    let sw = sw?;
    let sweep_s = t0.elapsed().as_secs_f64();
    let cycles = 2 * times.len();
    let solve_ms: f64 = sw
        .points
        .iter()
        .flat_map(|p| std::iter::once(&p.ds).chain(p.no_ds.as_ref()))
        .map(|c| c.solve_ms)
        .sum();
    let threads = rayon::current_num_threads();
    let mut out = serde_json::json!({
        "threads": threads, "nodes": sc.solve.nodes,
        "sweep": { "step_h": step, "cycles": cycles, "wall_s": sweep_s,
                   "sum_solve_ms": solve_ms, "unconverged": sw.unconverged() },
    });
    let mut study_s = None;
    if !a.no_study {
        let st = parse_step_h(&a.study_step)?;
        let t1 = std::time::Instant::now();
        let res = compute(&sc, st, false)?;
        let s = t1.elapsed().as_secs_f64();
        study_s = Some(s);
        let n: usize = res
            .iter()
            .map(|r| r.sweep.points.len() * if r.no_ds.is_some() { 2 } else { 1 })
            .sum();
        if let Some(o) = out.as_object_mut() {
            o.insert(
                "study".into(),
                serde_json::json!({ "step_h": st, "cases": res.len(), "cycles": n, "wall_s": s,
                    "unconverged": res.iter().map(|r| r.unconverged).sum::<usize>() }),
            );
        }
    }
    if a.flags.json {
        println!("{out}");
    } else {
        println!(
            "bench mission ({threads} rayon threads, nodes {:?})",
            sc.solve.nodes
        );
        println!(
            "  24-h sweep: {cycles} cycles (DS + no DS, step {step} h) in {sweep_s:.2} s wall, {:.0} ms per cycle of solver time, {} unconverged",
            solve_ms / cycles.max(1) as f64,
            sw.unconverged()
        );
        if let Some(s) = study_s {
            println!("  study ({} step): {s:.2} s wall", a.study_step);
        }
    }
    Ok(())
}
