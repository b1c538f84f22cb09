//! `dynsoar quality search` (the slow best-known search over the quality condition set, which
//! writes `tests/data/quality/best_known.json`) and `dynsoar bench quality` (the production
//! path measured against it). See docs/quality.md.

use anyhow::{bail, Context};
use dynsoar::config::{aircraft, companion};
use dynsoar::mission::adapter::OptimSolver;
use dynsoar::mission::sweep::{day_sweep, WarmPolicy};
use dynsoar::mission::{Scenario, SolveSettings};
use dynsoar::optim::quality::{
    conditions, neighbours, symmetric_neighbours, within_tolerance, BestKnownCase, BestKnownFile,
    CompanionSettings, Condition, CycleRecord, SettingsKind, BEST_KNOWN_FORMAT, BEST_KNOWN_VERSION,
};
use dynsoar::optim::search::{continuation, reintegrate, search_cycle, SearchSettings};
use dynsoar::optim::symmetry::Symmetry;
use dynsoar::optim::{solve_cycle, CycleProblem, CycleSolution, SqpSettings};
use dynsoar::physics::sun::paper_sun;
use dynsoar::runtime::companion::planner::{self, PlanRequest};
use indicatif::{ProgressBar, ProgressStyle};
use rayon::prelude::*;
use serde::Serialize;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

/// Where the committed best-known data lives.
pub const DEFAULT_DATA: &str = "tests/data/quality/best_known.json";

/// `dynsoar quality ...`.
#[derive(clap::Subcommand, Debug)]
pub enum Command {
    /// The exhaustive best-known search over the condition set (slow: tens of minutes).
    Search(SearchArgs),
    /// List the condition set.
    List,
    /// Write the best known points of a data file as a batch for the IPOPT peer
    /// (`tools/ipopt_peer.py --polish BATCH OUT`).
    IpoptExport(IpoptExportArgs),
    /// Take the IPOPT peer's polished points back: each is re-solved by the SQP from there,
    /// re-integrated, and replaces the best known when valid and better.
    IpoptImport(IpoptImportArgs),
}

/// Arguments of `dynsoar quality ipopt-export`.
#[derive(clap::Args, Debug)]
pub struct IpoptExportArgs {
    /// Cases.
    #[command(flatten)]
    pub sel: Selection,
    /// Best-known data.
    #[arg(long, default_value = DEFAULT_DATA)]
    pub data: PathBuf,
    /// Batch file to write.
    #[arg(long)]
    pub out: PathBuf,
}

/// Arguments of `dynsoar quality ipopt-import`.
#[derive(clap::Args, Debug)]
pub struct IpoptImportArgs {
    /// Best-known data (updated in place).
    #[arg(long, default_value = DEFAULT_DATA)]
    pub data: PathBuf,
    /// The peer's results (`OUT` of `--polish`).
    #[arg(long)]
    pub results: PathBuf,
}

/// Which cases to take.
#[derive(clap::Args, Debug, Clone)]
pub struct Selection {
    /// Only the cases of this group (day180, paper, companion).
    #[arg(long)]
    pub group: Option<String>,
    /// Only the first N cases (after --group).
    #[arg(long)]
    pub limit: Option<usize>,
    /// Only these cases (ids as `quality list` prints them, comma-separated; after --group
    /// and --limit).
    #[arg(long, value_delimiter = ',')]
    pub id: Vec<String>,
    /// Worker threads (cases in parallel).
    #[arg(long, default_value_t = 2)]
    pub threads: usize,
}

/// Arguments of `dynsoar quality search`.
#[derive(clap::Args, Debug)]
pub struct SearchArgs {
    /// Cases.
    #[command(flatten)]
    pub sel: Selection,
    /// Output file.
    #[arg(long, default_value = DEFAULT_DATA)]
    pub out: PathBuf,
    /// Also start from the cycles of an earlier file (e.g. the committed one) and keep the
    /// better; cases of that file outside the selection are carried over unchanged.
    #[arg(long)]
    pub from: Option<PathBuf>,
    /// Continuation rounds at most.
    #[arg(long, default_value_t = 4)]
    pub rounds: usize,
    /// Neighbours per case in the continuation.
    #[arg(long, default_value_t = 4)]
    pub neighbours: usize,
    /// Cycle-time seeds, s (default: the library's ladder 5-36 s).
    #[arg(long, value_delimiter = ',')]
    pub tf_seeds: Vec<f64>,
    /// How many coarse cycles are refined at the case's M (default 3).
    #[arg(long)]
    pub refine: Option<usize>,
    /// Skip the default 4-start multistart.
    #[arg(long)]
    pub no_default_multistart: bool,
    /// Only the selected cases that the `--from` file does not hold yet (the data grows in
    /// pieces; the cases it holds are carried over unchanged).
    #[arg(long, requires = "from")]
    pub missing: bool,
    /// Images per case in the continuation besides its neighbours: the nearest other cases
    /// mapped by the problem's symmetries (the mirror across the wind axis; in calm air a turn
    /// about the vertical).
    #[arg(long, default_value_t = 2)]
    pub images: usize,
    /// Skip the per-case search: start the continuation from the `--from` file's cycles
    /// (a cheap pass that carries the best cycles between neighbours and images).
    #[arg(long, requires = "from")]
    pub continuation_only: bool,
}

/// Arguments of `dynsoar bench quality`.
#[derive(clap::Args, Debug)]
pub struct BenchArgs {
    /// Cases.
    #[command(flatten)]
    pub sel: Selection,
    /// Best-known data.
    #[arg(long, default_value = DEFAULT_DATA)]
    pub data: PathBuf,
    /// One JSON object instead of the table.
    #[arg(long)]
    pub json: bool,
    /// Skip the `day` sweep of the day-180 cases.
    #[arg(long)]
    pub no_day_sweep: bool,
}

/// Run `dynsoar quality ...`.
pub fn run(c: Command) -> anyhow::Result<()> {
    match c {
        Command::Search(a) => search(a),
        Command::IpoptExport(a) => ipopt_export(a),
        Command::IpoptImport(a) => ipopt_import(a),
        Command::List => {
            for c in conditions() {
                println!(
                    "{:<14} {:?} lat {:+5.1} day {:3.0} {:5.2} h V_R {:4.1} p {:.2} H_R {:2.0} from {:5.1}",
                    c.id,
                    c.settings,
                    c.lat_deg,
                    c.day,
                    c.solar_time_h,
                    c.v_ref_mps,
                    c.exponent,
                    c.h_ref_m,
                    c.wind_from_deg
                );
            }
            Ok(())
        }
    }
}

fn selected(sel: &Selection) -> Vec<Condition> {
    let mut cs: Vec<Condition> = conditions()
        .into_iter()
        .filter(|c| sel.group.as_deref().is_none_or(|g| c.group == g))
        .collect();
    if let Some(n) = sel.limit {
        cs.truncate(n);
    }
    if !sel.id.is_empty() {
        cs.retain(|c| sel.id.contains(&c.id));
    }
    cs
}

fn bar(n: u64, what: &str) -> ProgressBar {
    let pb = ProgressBar::new(n);
    if let Ok(st) = ProgressStyle::with_template(
        "{msg} [{elapsed_precise}] {bar:40.cyan/blue} {pos}/{len} (eta {eta})",
    ) {
        pb.set_style(st);
    }
    pb.set_message(what.to_string());
    pb
}

fn pool(threads: usize) -> anyhow::Result<rayon::ThreadPool> {
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads.max(1))
        .build()
        .context("thread pool")
}

/// `f` over `items` on `threads` plain threads, results in order. The cases of the bench
/// run this way rather than on a rayon pool: a rayon worker that waits for a solve's own
/// pool runs other cases meanwhile, which would charge their time to the waiting case.
fn on_threads<T: Sync, R: Send>(threads: usize, items: &[T], f: impl Fn(&T) -> R + Sync) -> Vec<R> {
    let next = std::sync::atomic::AtomicUsize::new(0);
    let out: std::sync::Mutex<Vec<(usize, R)>> = std::sync::Mutex::new(Vec::new());
    std::thread::scope(|sc| {
        for _ in 0..threads.clamp(1, items.len().max(1)) {
            sc.spawn(|| loop {
                let i = next.fetch_add(1, std::sync::atomic::Ordering::SeqCst);
                let Some(item) = items.get(i) else { break };
                let r = f(item);
                out.lock().unwrap_or_else(|e| e.into_inner()).push((i, r));
            });
        }
    });
    let mut v = out.into_inner().unwrap_or_else(|e| e.into_inner());
    v.sort_by_key(|x| x.0);
    v.into_iter().map(|x| x.1).collect()
}

fn read_data(p: &Path) -> anyhow::Result<BestKnownFile> {
    let text =
        std::fs::read_to_string(p).with_context(|| format!("cannot read {}", p.display()))?;
    let f: BestKnownFile = serde_json::from_str(&text)
        .with_context(|| format!("{} is not a best-known file", p.display()))?;
    if f.format != BEST_KNOWN_FORMAT || f.version != BEST_KNOWN_VERSION {
        bail!(
            "{}: format {} version {} (expected {BEST_KNOWN_FORMAT} {BEST_KNOWN_VERSION})",
            p.display(),
            f.format,
            f.version
        );
    }
    Ok(f)
}

fn record(p: &CycleProblem, s: &CycleSolution, set: &SearchSettings, by: &str) -> CycleRecord {
    let chk = reintegrate(p, s, set.check_substeps);
    CycleRecord::from_solution(s, by, chk.avg_net_power_w, chk.max_defect)
}

/// One problem's search state: its problem, best cycle and who found it.
struct Slot {
    problem: CycleProblem,
    best: Option<CycleSolution>,
    by: String,
}

fn search(a: SearchArgs) -> anyhow::Result<()> {
    let t0 = Instant::now();
    let ac = aircraft::load_or_default(None)?;
    let comp = companion::load_or_default(None)?.cycle_settings();
    let earlier = match &a.from {
        Some(p) => Some(read_data(p)?),
        None => None,
    };
    let mut cases = selected(&a.sel);
    if a.missing {
        if let Some(f) = &earlier {
            cases.retain(|c| !f.cases.iter().any(|e| e.condition == *c));
        }
    }
    if cases.is_empty() {
        bail!(
            "no case selected{}",
            if a.missing {
                " (the --from file holds every selected case)"
            } else {
                ""
            }
        );
    }
    let mut set = SearchSettings::default();
    if !a.tf_seeds.is_empty() {
        set.tf_seeds_s.clone_from(&a.tf_seeds);
    }
    if let Some(r) = a.refine {
        set.refine = r;
    }
    set.default_multistart = !a.no_default_multistart;
    let pool = pool(a.sel.threads)?;
    // Problems: the DS problem of each case, then each one's no-DS twin.
    let n = cases.len();
    let mut slots: Vec<Slot> = Vec::with_capacity(2 * n);
    for with_wind in [true, false] {
        for c in &cases {
            let p = c.problem(&ac.aircraft(), &comp);
            slots.push(Slot {
                problem: if with_wind { p } else { p.without_wind() },
                best: None,
                by: String::new(),
            });
        }
    }
    // Problem `i`'s record in the earlier file (the DS problems first, then the no-DS ones).
    let earlier_of = |i: usize| -> Option<&CycleRecord> {
        let e = earlier
            .as_ref()?
            .cases
            .iter()
            .find(|e| e.condition == cases[i % n])?;
        if i < n {
            e.ds.as_ref()
        } else {
            e.no_ds.as_ref()
        }
    };
    let warm_of = |i: usize| earlier_of(i)?.to_solution();
    let earlier_by = |i: usize| earlier_of(i).map(|r| r.found_by.clone());
    eprintln!(
        "quality search: {n} cases ({} problems), {} threads",
        slots.len(),
        a.sel.threads
    );
    let pb = bar(slots.len() as u64, "seeds");
    let found: Vec<(Option<CycleSolution>, String)> = if a.continuation_only {
        (0..slots.len())
            .map(|i| (warm_of(i), earlier_by(i).unwrap_or_default()))
            .collect()
    } else {
        pool.install(|| {
            slots
                .par_iter()
                .enumerate()
                .map(|(i, s)| {
                    let w = warm_of(i);
                    let warm: Vec<&CycleSolution> = w.iter().collect();
                    let r = match search_cycle(&s.problem, &warm, &set) {
                        Ok(o) => (o.best, o.best_label),
                        Err(e) => (None, format!("error: {e}")),
                    };
                    pb.inc(1);
                    r
                })
                .collect()
        })
    };
    pb.finish_and_clear();
    for (s, (b, by)) in slots.iter_mut().zip(found) {
        s.best = b;
        s.by = by;
    }
    eprintln!(
        "seeds done in {:.0} s; {} of {} problems have a valid cycle",
        t0.elapsed().as_secs_f64(),
        slots.iter().filter(|s| s.best.is_some()).count(),
        slots.len()
    );
    write_file(&a, &ac, &comp, &cases, &slots, earlier.as_ref(), &set)?;
    // Continuation, DS and no-DS problems separately (same neighbour lists).
    let ds_problems: Vec<CycleProblem> = slots[..n].iter().map(|s| s.problem.clone()).collect();
    let near = neighbours(&cases, &ds_problems, a.neighbours);
    for half in [0usize, 1] {
        let range = half * n..(half + 1) * n;
        let problems: Vec<CycleProblem> = slots[range.clone()]
            .iter()
            .map(|s| s.problem.clone())
            .collect();
        // The neighbours as they are, then the images of the nearest others (the no-DS
        // problems are calm: their images include turns, so they are found on their own keys).
        let same = |i: usize, j: usize| cases[i].settings == cases[j].settings;
        let images = symmetric_neighbours(&problems, &same, a.images);
        let nb: Vec<Vec<(usize, Symmetry)>> = near
            .iter()
            .zip(images)
            .map(|(v, im)| {
                v.iter()
                    .map(|&j| (j, Symmetry::IDENTITY))
                    .chain(im)
                    .collect()
            })
            .collect();
        let mut best: Vec<Option<CycleSolution>> = slots[range.clone()]
            .iter()
            .map(|s| s.best.clone())
            .collect();
        let before: Vec<f64> = best
            .iter()
            .map(|b| b.as_ref().map_or(f64::NEG_INFINITY, |s| s.avg_net_power_w))
            .collect();
        let what = if half == 0 {
            "continuation DS"
        } else {
            "continuation no-DS"
        };
        let pb = bar((n * a.rounds) as u64, what);
        let improved =
            pool.install(|| continuation(&problems, &nb, &mut best, &set, a.rounds, &|| pb.inc(1)));
        pb.finish_and_clear();
        for (k, b) in best.into_iter().enumerate() {
            let s = &mut slots[range.start + k];
            if let Some(b) = b {
                if b.avg_net_power_w > before[k] {
                    s.by = format!("continuation ({})", s.by);
                    s.best = Some(b);
                }
            }
        }
        eprintln!(
            "{what}: {improved} improvements, {:.0} s so far",
            t0.elapsed().as_secs_f64()
        );
        write_file(&a, &ac, &comp, &cases, &slots, earlier.as_ref(), &set)?;
    }
    eprintln!(
        "wrote {} ({n} cases) in {:.0} s",
        a.out.display(),
        t0.elapsed().as_secs_f64()
    );
    Ok(())
}

fn write_file(
    a: &SearchArgs,
    ac: &aircraft::AircraftFile,
    comp: &CompanionSettings,
    cases: &[Condition],
    slots: &[Slot],
    earlier: Option<&BestKnownFile>,
    set: &SearchSettings,
) -> anyhow::Result<()> {
    let n = cases.len();
    let mine: Vec<BestKnownCase> = cases
        .iter()
        .enumerate()
        .map(|(i, c)| {
            let (d, nd) = (&slots[i], &slots[n + i]);
            BestKnownCase {
                condition: c.clone(),
                nodes: d.problem.ocp.nodes,
                h_min_m: d.problem.ocp.h_min_m,
                control_rate_weight_w: d.problem.ocp.control_rate_weight_w,
                ds: d.best.as_ref().map(|s| record(&d.problem, s, set, &d.by)),
                no_ds: nd
                    .best
                    .as_ref()
                    .map(|s| record(&nd.problem, s, set, &nd.by)),
            }
        })
        .collect();
    // All cases in the set's order: this run's, else the earlier file's.
    let all: Vec<BestKnownCase> = conditions()
        .into_iter()
        .filter_map(|c| {
            mine.iter()
                .find(|m| m.condition == c)
                .cloned()
                .or_else(|| earlier?.cases.iter().find(|e| e.condition == c).cloned())
        })
        .collect();
    let f = BestKnownFile {
        format: BEST_KNOWN_FORMAT.into(),
        version: BEST_KNOWN_VERSION,
        command: std::iter::once("dynsoar".to_string())
            .chain(std::env::args().skip(1))
            .collect::<Vec<_>>()
            .join(" "),
        aircraft: ac.name.clone(),
        companion: *comp,
        search: format!(
            "per problem: t_f seeds {:?} s x both senses x 2 shapes solved at M = {} and the best {} \
             refined at the case's M, the previous best as a warm start, {}; \
             then continuation from the {} nearest cases and {} symmetric images, at most {} \
             rounds; every cycle re-integrated at {} RK4 steps per interval (average power \
             within max({} %, {} W), scaled defect <= {})",
            set.tf_seeds_s,
            set.coarse_nodes,
            set.refine,
            if set.default_multistart {
                "the default multistart"
            } else {
                "no default multistart"
            },
            a.neighbours,
            a.images,
            a.rounds,
            set.check_substeps,
            set.check_rel * 100.0,
            set.check_abs_w,
            set.check_defect
        ),
        cases: all,
    };
    if let Some(d) = a.out.parent() {
        if !d.as_os_str().is_empty() {
            std::fs::create_dir_all(d)?;
        }
    }
    let tmp = a.out.with_extension("tmp");
    std::fs::write(&tmp, serde_json::to_string(&f)?)
        .with_context(|| format!("cannot write {}", tmp.display()))?;
    std::fs::rename(&tmp, &a.out).with_context(|| format!("cannot write {}", a.out.display()))?;
    Ok(())
}

/// What the production path plans for one case.
#[derive(Debug, Clone, Serialize)]
pub struct BenchRow {
    /// Case id.
    pub id: String,
    /// Group.
    pub group: String,
    /// Best known DS, W.
    pub best_ds_w: Option<f64>,
    /// Production DS (None: no converged plan), W.
    pub ds_w: Option<f64>,
    /// Best known no-DS, W.
    pub best_no_ds_w: Option<f64>,
    /// Production no-DS, W.
    pub no_ds_w: Option<f64>,
    /// Production DS within tolerance of the best known.
    pub ds_ok: bool,
    /// Production no-DS within tolerance.
    pub no_ds_ok: bool,
    /// The production DS plan is below its no-DS plan although the best known DS is above.
    pub wrong_side: bool,
    /// Production wall time of the case (DS + no-DS), s.
    pub wall_s: f64,
}

/// The production path for a paper-settings problem: what `optimize` runs (the default
/// multistart of `solve_cycle`). `None` when it does not converge.
fn production_paper(p: &CycleProblem) -> Option<f64> {
    let s = solve_cycle(p, &SqpSettings::default(), None).ok()?;
    s.converged.then_some(s.avg_net_power_w)
}

/// The production path for a companion-settings case: the planner's first plan (no warm
/// start) and its no-wind comparison, as the companion requests them.
fn production_companion(
    c: &Condition,
    ac: &aircraft::AircraftFile,
    comp: &CompanionSettings,
    file: &companion::CompanionFile,
) -> (Option<f64>, Option<f64>) {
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
        deadline: Instant::now() + Duration::from_secs_f64(file.planner.deadline_s),
        with_no_wind: true,
        soc: 1.0,
        warm: None,
        warm_no_wind: None,
        full_search: false,
    };
    let out = planner::solve(req);
    (out.plan.map(|p| p.avg_net_power_w), out.no_wind_power_w)
}

/// The day-180 cases as `dynsoar day --day 180 --step 1h --h-min 1 --thrust-max-n 30
/// --v-min 7.7929 --tf-min 4 --tf-max 40` solves them (one sweep, warm from the previous
/// hour): DS and no-DS average net power per whole hour.
fn day_sweep_180(ac: &aircraft::AircraftFile) -> anyhow::Result<Vec<(f64, f64, Option<f64>)>> {
    let mut env = dynsoar::config::environment::load_or_default(None)?;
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
    let solver = OptimSolver::new(&sc)?;
    let site = dynsoar::mission::study::site_of(&sc);
    let times: Vec<f64> = (0..24).map(|h| h as f64).collect();
    let sw = day_sweep(&solver, &site, &times, true, WarmPolicy::Neighbour, &|| {})?;
    Ok(sw
        .points
        .iter()
        .map(|p| {
            (
                p.solar_time_h,
                p.ds.p_sp_w(),
                p.no_ds.as_ref().map(|c| c.p_sp_w()),
            )
        })
        .collect())
}

struct Figures {
    n: usize,
    both: usize,
    ds: usize,
    no_ds: usize,
    wrong: usize,
    beaten: usize,
    /// Rows without a best known (not counted in the others).
    missing: usize,
}

/// The figures over the rows that have a best known for both the DS and the no-DS problem
/// (a case without one cannot be judged; [`Figures::missing`] counts them).
fn figures(all: &[BenchRow]) -> Figures {
    let rows: Vec<&BenchRow> = all
        .iter()
        .filter(|r| r.best_ds_w.is_some() && r.best_no_ds_w.is_some())
        .collect();
    let missing = all.len() - rows.len();
    let beaten = rows
        .iter()
        .filter(|r| {
            let up = |v: Option<f64>, b: Option<f64>| match (v, b) {
                (Some(v), Some(b)) => v > b + (0.01 * b.abs()).max(0.5),
                _ => false,
            };
            up(r.ds_w, r.best_ds_w) || up(r.no_ds_w, r.best_no_ds_w)
        })
        .count();
    Figures {
        n: rows.len(),
        both: rows.iter().filter(|r| r.ds_ok && r.no_ds_ok).count(),
        ds: rows.iter().filter(|r| r.ds_ok).count(),
        no_ds: rows.iter().filter(|r| r.no_ds_ok).count(),
        wrong: rows.iter().filter(|r| r.wrong_side).count(),
        beaten,
        missing,
    }
}

fn row(
    c: &Condition,
    e: Option<&BestKnownCase>,
    ds: Option<f64>,
    no_ds: Option<f64>,
    wall_s: f64,
) -> BenchRow {
    let best_ds = e.and_then(|e| e.ds.as_ref()).map(|r| r.avg_net_power_w);
    let best_no = e.and_then(|e| e.no_ds.as_ref()).map(|r| r.avg_net_power_w);
    let ok = |v: Option<f64>, b: Option<f64>| match (v, b) {
        (Some(v), Some(b)) => within_tolerance(v, b),
        (_, None) => true,
        (None, Some(_)) => false,
    };
    let wrong_side = match (best_ds, best_no) {
        (Some(bd), Some(bn)) if bd > bn => {
            ds.unwrap_or(f64::NEG_INFINITY) < no_ds.unwrap_or(f64::NEG_INFINITY)
        }
        _ => false,
    };
    BenchRow {
        id: c.id.clone(),
        group: c.group.clone(),
        best_ds_w: best_ds,
        ds_w: ds,
        best_no_ds_w: best_no,
        no_ds_w: no_ds,
        ds_ok: ok(ds, best_ds),
        no_ds_ok: ok(no_ds, best_no),
        wrong_side,
        wall_s,
    }
}

/// Run `dynsoar bench quality`.
pub fn bench(a: BenchArgs) -> anyhow::Result<()> {
    let t0 = Instant::now();
    let data = read_data(&a.data)?;
    let ac = aircraft::load_or_default(None)?;
    let file = companion::load_or_default(None)?;
    let comp = file.cycle_settings();
    if comp != data.companion {
        bail!(
            "{}: made for companion settings {:?}, the current ones are {:?}; regenerate it",
            a.data.display(),
            data.companion,
            comp
        );
    }
    let cases = selected(&a.sel);
    let pb = bar(cases.len() as u64, "production path");
    let rows: Vec<BenchRow> = on_threads(a.sel.threads, &cases, |c| {
        let t = Instant::now();
        let e = data.cases.iter().find(|e| e.condition == *c);
        let (ds, no_ds) = match c.settings {
            SettingsKind::Paper => {
                let p = c.problem(&ac.aircraft(), &comp);
                (production_paper(&p), production_paper(&p.without_wind()))
            }
            SettingsKind::Companion => production_companion(c, &ac, &comp, &file),
        };
        pb.inc(1);
        row(c, e, ds, no_ds, t.elapsed().as_secs_f64())
    });
    pb.finish_and_clear();
    let day_rows: Vec<BenchRow> = if !a.no_day_sweep && cases.iter().any(|c| c.group == "day180") {
        let t = Instant::now();
        let sw = day_sweep_180(&ac)?;
        let wall = t.elapsed().as_secs_f64();
        cases
            .iter()
            .filter(|c| c.group == "day180")
            .filter_map(|c| {
                let (_, d, nd) = sw.iter().find(|x| x.0 == c.solar_time_h)?;
                let e = data.cases.iter().find(|e| e.condition == *c);
                Some(row(c, e, Some(*d), *nd, wall / 24.0))
            })
            .collect()
    } else {
        Vec::new()
    };
    let f = figures(&rows);
    let fd = figures(&day_rows);
    let pct = |k: usize, n: usize| 100.0 * k as f64 / n.max(1) as f64;
    if a.json {
        println!(
            "{}",
            serde_json::json!({
                "data": a.data.display().to_string(),
                "cases": f.n,
                "within_tolerance_both": f.both, "within_tolerance_ds": f.ds,
                "within_tolerance_no_ds": f.no_ds,
                "fraction_within_tolerance": pct(f.both, f.n) / 100.0,
                "ds_below_no_ds_wrongly": f.wrong,
                "best_known_beaten": f.beaten,
                "cases_without_best_known": f.missing,
                "rows": rows,
                "day_sweep": {
                    "cases": fd.n, "within_tolerance_both": fd.both,
                    "ds_below_no_ds_wrongly": fd.wrong, "rows": day_rows,
                },
                "wall_s": t0.elapsed().as_secs_f64(),
            })
        );
        return Ok(());
    }
    let w = |v: Option<f64>| v.map_or("-".to_string(), |x| format!("{x:+.2}"));
    println!(
        "quality of the production path against {}",
        a.data.display()
    );
    println!("  tolerance: within max(1 %, 0.5 W) of the best known average net power");
    println!(
        "  {:<14} {:>9} {:>9} {:>4} {:>9} {:>9} {:>4} {:>5} {:>6}",
        "case", "best DS", "DS", "ok", "best noDS", "noDS", "ok", "wrong", "s"
    );
    let yn = |b: bool| if b { "yes" } else { "NO" };
    for r in rows.iter().chain(day_rows.iter()) {
        println!(
            "  {:<14} {:>9} {:>9} {:>4} {:>9} {:>9} {:>4} {:>5} {:>6.1}",
            if day_rows.iter().any(|d| std::ptr::eq(d, r)) {
                format!("{} day", r.id)
            } else {
                r.id.clone()
            },
            w(r.best_ds_w),
            w(r.ds_w),
            yn(r.ds_ok),
            w(r.best_no_ds_w),
            w(r.no_ds_w),
            yn(r.no_ds_ok),
            if r.wrong_side { "YES" } else { "" },
            r.wall_s
        );
    }
    for g in ["day180", "paper", "companion"] {
        let sub: Vec<BenchRow> = rows.iter().filter(|r| r.group == g).cloned().collect();
        if sub.is_empty() {
            continue;
        }
        let s = figures(&sub);
        println!(
            "  {g:<10}: {}/{} within tolerance ({:.1} %; DS {}, no-DS {}), DS below no-DS wrongly: {}{}",
            s.both,
            s.n,
            pct(s.both, s.n),
            s.ds,
            s.no_ds,
            s.wrong,
            if s.missing > 0 {
                format!(" ({} cases without a best known, not counted)", s.missing)
            } else {
                String::new()
            }
        );
    }
    println!(
        "all cases: {}/{} = {:.1} % within tolerance (DS and no-DS; DS alone {:.1} %, no-DS alone {:.1} %); \
         DS plan below the no-DS plan although the best known DS is above: {}; best known beaten: {}; \
         cases without a best known (not counted): {}",
        f.both,
        f.n,
        pct(f.both, f.n),
        pct(f.ds, f.n),
        pct(f.no_ds, f.n),
        f.wrong,
        f.beaten,
        f.missing
    );
    if fd.n > 0 {
        println!(
            "day sweep (dynsoar day --day 180 --step 1h ...): {}/{} hours within tolerance ({:.1} %), DS below no-DS wrongly: {}",
            fd.both,
            fd.n,
            pct(fd.both, fd.n),
            fd.wrong
        );
    }
    println!("wall {:.0} s", t0.elapsed().as_secs_f64());
    Ok(())
}

/// The problem of a batch id `<case id>/ds` or `<case id>/no_ds`.
fn problem_of(
    id: &str,
    data: &BestKnownFile,
    ac: &aircraft::AircraftFile,
) -> Option<(usize, bool, CycleProblem)> {
    let (case, which) = id.rsplit_once('/')?;
    let i = data.cases.iter().position(|e| e.condition.id == case)?;
    let p = data.cases[i]
        .condition
        .problem(&ac.aircraft(), &data.companion);
    match which {
        "ds" => Some((i, true, p)),
        "no_ds" => Some((i, false, p.without_wind())),
        _ => None,
    }
}

fn ipopt_export(a: IpoptExportArgs) -> anyhow::Result<()> {
    let data = read_data(&a.data)?;
    let ac = aircraft::load_or_default(None)?;
    let mut items = Vec::new();
    for c in selected(&a.sel) {
        let Some(e) = data.cases.iter().find(|e| e.condition == c) else {
            continue;
        };
        for (which, r) in [("ds", &e.ds), ("no_ds", &e.no_ds)] {
            let id = format!("{}/{which}", c.id);
            let (Some(r), Some((_, _, p))) = (r, problem_of(&id, &data, &ac)) else {
                continue;
            };
            let Some(sol) = r.to_solution() else { continue };
            let tr = dynsoar::optim::transcription::Transcription::new(&p, sol.turn_sign);
            let Some(z) = tr.pack(&sol) else { continue };
            items.push(serde_json::json!({
                "id": id,
                "avg_net_power_w": r.avg_net_power_w,
                "z_best": z,
                "export": dynsoar::optim::export::export_ocp(&p, sol.turn_sign),
            }));
        }
    }
    std::fs::write(
        &a.out,
        serde_json::to_string(&serde_json::json!({ "problems": items }))?,
    )
    .with_context(|| format!("cannot write {}", a.out.display()))?;
    eprintln!("wrote {} problems to {}", items.len(), a.out.display());
    Ok(())
}

fn ipopt_import(a: IpoptImportArgs) -> anyhow::Result<()> {
    let mut data = read_data(&a.data)?;
    let ac = aircraft::load_or_default(None)?;
    let set = SearchSettings::default();
    let text = std::fs::read_to_string(&a.results)
        .with_context(|| format!("cannot read {}", a.results.display()))?;
    let res: serde_json::Value = serde_json::from_str(&text)
        .with_context(|| format!("{} is not a polish result", a.results.display()))?;
    let items = res["results"].as_array().cloned().unwrap_or_default();
    let mut replaced = 0;
    for r in &items {
        let id = r["id"].as_str().unwrap_or_default();
        let Some((i, ds, p)) = problem_of(id, &data, &ac) else {
            eprintln!("{id}: unknown problem, skipped");
            continue;
        };
        let z: Vec<f64> = r["z"]
            .as_array()
            .map(|v| v.iter().filter_map(|x| x.as_f64()).collect())
            .unwrap_or_default();
        let old = if ds {
            data.cases[i].ds.clone()
        } else {
            data.cases[i].no_ds.clone()
        };
        let Some(old) = old else { continue };
        let sign = old.turn_sign;
        let tr = dynsoar::optim::transcription::Transcription::new(&p, sign);
        if z.len() != tr.n() {
            eprintln!("{id}: {} values, expected {}", z.len(), tr.n());
            continue;
        }
        let m = tr.m;
        let rec = CycleRecord {
            states: (0..=m).map(|k| tr.state(&z, k).to_array()).collect(),
            controls: (0..m).map(|k| tr.control(&z, k).to_array()).collect(),
            tf_s: z[tr.itf()],
            ..old.clone()
        };
        let Some(start) = rec.to_solution() else {
            continue;
        };
        let found = dynsoar::optim::search::solve_from(&p, &start, &set)?;
        let ipopt_w = r["avg_net_power_w"].as_f64().unwrap_or(f64::NAN);
        match found {
            Some((sol, chk)) if chk.agrees(&set) => {
                let better = sol.avg_net_power_w
                    > old.avg_net_power_w + (1e-4 * old.avg_net_power_w.abs()).max(0.01);
                eprintln!(
                    "{id}: best known {:+.3} W, IPOPT {ipopt_w:+.3} W, SQP from there {:+.3} W{}",
                    old.avg_net_power_w,
                    sol.avg_net_power_w,
                    if better { " (replaced)" } else { "" }
                );
                if better {
                    let nr = CycleRecord::from_solution(
                        &sol,
                        &format!("IPOPT polish ({})", old.found_by),
                        chk.avg_net_power_w,
                        chk.max_defect,
                    );
                    if ds {
                        data.cases[i].ds = Some(nr);
                    } else {
                        data.cases[i].no_ds = Some(nr);
                    }
                    replaced += 1;
                }
            }
            _ => eprintln!(
                "{id}: best known {:+.3} W, IPOPT {ipopt_w:+.3} W, not confirmed by the SQP and the re-integration",
                old.avg_net_power_w
            ),
        }
    }
    let tmp = a.data.with_extension("tmp");
    std::fs::write(&tmp, serde_json::to_string(&data)?)?;
    std::fs::rename(&tmp, &a.data)?;
    eprintln!(
        "{replaced} of {} replaced in {}",
        items.len(),
        a.data.display()
    );
    Ok(())
}
