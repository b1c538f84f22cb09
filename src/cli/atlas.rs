//! `dynsoar atlas build`: the cycle atlas shipped under `params/atlas/` (best-known cycles
//! over a grid of conditions, warm starts of the production solves; see
//! `dynsoar::optim::atlas`), and `dynsoar atlas check`.

use anyhow::Context;
use dynsoar::config::aircraft;
use dynsoar::optim::atlas::{Atlas, BuildInfo, Entry, Key};
use dynsoar::optim::symmetry::Symmetry;
use dynsoar::optim::{problem_with_sun, CycleProblem, OcpSettings};
use dynsoar::physics::sun::paper_sun;
use dynsoar::physics::wind::{WindField, WindProfile};
use std::path::PathBuf;

/// The settings an atlas serves.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum AtlasSettings {
    /// The paper's problem as `dynsoar day` and `optimize` solve it: M = 100, h_min 1 m,
    /// no smoothing.
    Paper,
    /// The companion's: M = 40, clearance 2.5 m, smoothing 10 W.
    Companion,
}

/// `dynsoar atlas ...`.
#[derive(clap::Subcommand, Debug)]
pub enum Command {
    /// Search the best-known cycle at every condition of the atlas grid and write the atlas.
    Build(BuildArgs),
    /// Load an atlas for the paper glider and its M, or report why it is refused.
    Check(CheckArgs),
}

/// Arguments of `dynsoar atlas build`.
#[derive(clap::Args, Debug)]
#[command(
    after_help = "Examples:\n  nice -n 10 dynsoar atlas build --settings companion --threads 1\n  nice -n 10 dynsoar atlas build --settings paper --threads 1\n\nThe grid (solar hours of day 180 at 45 deg N, wind directions, wind speeds at 20 m and\nexponents, and calm air under suns of days 80, 180 and 355) is fixed, so\nthe file is reproducible; rebuild the binary to ship a new file.\n\nTo raise the no-wind cycles alone, keeping every DS entry:\n  dynsoar atlas build --settings companion --threads 2 --rounds 2 \\\n      --from params/atlas/paper_glider_m40_companion.json --calm-only\n\nTo add the conditions of a widened grid, keeping every wind entry already shipped:\n  dynsoar atlas build --settings companion --threads 2 --rounds 1 \\\n      --from params/atlas/paper_glider_m40_companion.json --keep-earlier"
)]
pub struct BuildArgs {
    /// Which settings.
    #[arg(long, value_enum)]
    pub settings: AtlasSettings,
    /// Output file (default: params/atlas/paper_glider_m100.json or
    /// params/atlas/paper_glider_m40_companion.json).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Worker threads.
    #[arg(long, default_value_t = 1)]
    pub threads: usize,
    /// Only the first N conditions of the grid (a quick look).
    #[arg(long)]
    pub limit: Option<usize>,
    /// Continuation rounds between neighbouring conditions after the search (0: none).
    #[arg(long, default_value_t = 3)]
    pub rounds: usize,
    /// Neighbours each condition continues from (images under the problem's symmetries
    /// count: a mirror image, a calm cycle turned to another sun azimuth).
    #[arg(long, default_value_t = 4)]
    pub neighbours: usize,
    /// Start from this atlas's entries instead of searching again (conditions it lacks are
    /// searched); the continuation then improves them.
    #[arg(long)]
    pub from: Option<PathBuf>,
    /// With `--from`: search and continue only the calm-air conditions (the no-wind
    /// cycles); every other entry is kept as the earlier atlas has it.
    #[arg(long, requires = "from")]
    pub calm_only: bool,
    /// With `--from`: keep every wind entry of the earlier atlas as it is; only the conditions
    /// it lacks and the calm-air ones are searched and continued (a grid widened without
    /// moving the cycles already shipped).
    #[arg(long, requires = "from", conflicts_with = "calm_only")]
    pub keep_earlier: bool,
}

/// Arguments of `dynsoar atlas check`.
#[derive(clap::Args, Debug)]
pub struct CheckArgs {
    /// The atlas file.
    pub file: PathBuf,
    /// Node count it must serve.
    #[arg(long, default_value_t = 100)]
    pub nodes: usize,
}

/// One grid condition.
#[derive(Clone, Copy, Debug)]
struct Condition {
    day: f64,
    hour: f64,
    wind_from_deg: f64,
    v20_mps: f64,
    exponent: f64,
}

/// Days and solar hours at 45 deg N with calm-air entries only. A calm
/// cycle depends only on the sun's elevation and intensity (every azimuth is a turned
/// image), and the low-sun cycles, which bank toward the sun, change most with the
/// elevation, and more than in proportion with the intensity:
/// - day 180 (`I_1` 138.5 W, the aphelion): elevations 0.7-57 deg, about every 3 deg up to
///   33 deg;
/// - day 80 (144.5 W, the equinox): 2.9-33 deg, about every 6 deg;
/// - day 355 (148.0 W, near the perihelion): 0.8-21.6 deg (its noon), about every 3 deg.
const CALM_SUNS: [(f64, f64); 27] = [
    (180.0, 4.4),
    (180.0, 4.5),
    (180.0, 4.7),
    (180.0, 5.0),
    (180.0, 5.6),
    (180.0, 5.9),
    (180.0, 6.2),
    (180.0, 6.5),
    (180.0, 6.8),
    (180.0, 7.2),
    (180.0, 7.6),
    (180.0, 9.0),
    (180.0, 10.0),
    (80.0, 6.3),
    (80.0, 6.8),
    (80.0, 7.4),
    (80.0, 8.0),
    (80.0, 8.7),
    (80.0, 9.4),
    (355.0, 7.8),
    (355.0, 8.1),
    (355.0, 8.4),
    (355.0, 8.8),
    (355.0, 9.3),
    (355.0, 9.9),
    (355.0, 10.6),
    (355.0, 12.0),
];

/// The grid's night: a solar hour of day 180 with the sun below the horizon (one calm
/// condition, the sun's direction does not matter).
const NIGHT_HOUR: f64 = 1.3;

/// The grid: solar hours of day 180 at 45 deg N (night once: the sun's azimuth does not
/// matter there), wind directions, speeds at 20 m (calm air included: the no-wind cycles the
/// DS plans are compared with) and exponents, then the calm-only suns of [`CALM_SUNS`].
fn grid(s: AtlasSettings) -> Vec<Condition> {
    let (hours, dirs, speeds, exps): (&[f64], &[f64], &[f64], &[f64]) = match s {
        AtlasSettings::Paper => (
            &[5.5, 6.5, 7.5, 9.5, 12.5, 15.5, 16.5, 17.5, 18.5, 19.5],
            &[0.0, 90.0, 180.0, 270.0],
            &[0.0, 3.0, 6.1, 9.7, 13.0],
            &[0.22, 0.36],
        ),
        AtlasSettings::Companion => (
            &[5.3, 8.2, 11.7, 15.4, 18.7],
            &[0.0, 180.0],
            &[0.0, 4.6, 7.9, 11.2],
            &[0.16, 0.31],
        ),
    };
    let mut out = Vec::new();
    // Night first, then the day; within each sun, the speeds in increasing order so that each
    // condition continues from the previous one.
    for &hour in std::iter::once(&NIGHT_HOUR).chain(hours.iter()) {
        let ds: &[f64] = if hour == NIGHT_HOUR { &[0.0] } else { dirs };
        for &wind_from_deg in ds {
            for (ei, &exponent) in exps.iter().enumerate() {
                for &v20_mps in speeds {
                    // Calm air has no exponent and no wind axis: calm conditions for the
                    // winds from the north and the south only (the others' are turned images).
                    if v20_mps == 0.0 && (ei > 0 || wind_from_deg % 180.0 != 0.0) {
                        continue;
                    }
                    out.push(Condition {
                        day: 180.0,
                        hour,
                        wind_from_deg,
                        v20_mps,
                        exponent,
                    });
                }
            }
        }
    }
    // (A calm sun the day's hours already have is not repeated.)
    let extra: Vec<Condition> = CALM_SUNS
        .iter()
        .filter(|&&(day, hour)| !(day == 180.0 && hours.contains(&hour)))
        .map(|&(day, hour)| Condition {
            day,
            hour,
            wind_from_deg: 0.0,
            v20_mps: 0.0,
            exponent: exps[0],
        })
        .collect();
    out.extend(extra);
    out
}

fn ocp_of(s: AtlasSettings, ac: &aircraft::AircraftFile) -> OcpSettings {
    let mut o = OcpSettings::for_aircraft(&ac.aircraft());
    match s {
        AtlasSettings::Paper => {
            o.nodes = 100;
            o.h_min_m = 1.0;
            o.thrust_max_n = 30.0;
            o.v_min_mps = 7.7929;
        }
        AtlasSettings::Companion => {
            o.nodes = 40;
            o.h_min_m = 2.5;
            o.control_rate_weight_w = 10.0;
        }
    }
    o
}

/// Whether a grid condition is searched (rather than taken as the earlier atlas has it):
/// every calm condition, and with `calm_only` unset every condition the earlier atlas lacks.
fn is_searched(has_earlier: bool, calm: bool, calm_only: bool) -> bool {
    calm || (!has_earlier && !calm_only)
}

/// Whether a grid condition keeps, through the continuation, what the search gave it: with
/// `calm_only` every wind condition, with `keep_earlier` every wind condition the earlier
/// atlas has.
fn is_kept(has_earlier: bool, calm: bool, calm_only: bool, keep_earlier: bool) -> bool {
    !calm && (calm_only || (keep_earlier && has_earlier))
}

fn problem_of(s: AtlasSettings, ac: &aircraft::AircraftFile, c: &Condition) -> CycleProblem {
    let mut wind = WindField::new(WindProfile::PowerLaw {
        v_ref_mps: c.v20_mps,
        h_ref_m: 20.0,
        exponent: c.exponent,
    });
    wind.from_rad = c.wind_from_deg.to_radians();
    problem_with_sun(
        ac.aircraft(),
        wind,
        &paper_sun(45.0, c.day, c.hour),
        1.0,
        ocp_of(s, ac),
    )
}

/// A line above the progress bar, or on stderr when there is no bar (not a terminal).
fn say(pb: &indicatif::ProgressBar, line: String) {
    if pb.is_hidden() {
        eprintln!("{line}");
    } else {
        pb.println(line);
    }
}

/// Run `dynsoar atlas ...`.
pub fn run(c: Command) -> anyhow::Result<()> {
    match c {
        Command::Build(a) => build(a),
        Command::Check(a) => {
            let ac = aircraft::load_or_default(None)?;
            let at = Atlas::load(&a.file, &ac.aircraft(), a.nodes)?;
            println!(
                "{}: {} entries, M = {}, aircraft {} ({}), built by `{}`",
                a.file.display(),
                at.entries.len(),
                at.nodes,
                at.aircraft,
                at.build.settings,
                at.build.command
            );
            Ok(())
        }
    }
}

fn build(a: BuildArgs) -> anyhow::Result<()> {
    use dynsoar::optim::search::{continuation, search_cycle, SearchSettings};
    use rayon::prelude::*;
    let ac = aircraft::load_or_default(None)?;
    let (name, label) = match a.settings {
        AtlasSettings::Paper => ("params/atlas/paper_glider_m100.json", "paper"),
        AtlasSettings::Companion => ("params/atlas/paper_glider_m40_companion.json", "companion"),
    };
    let out = a.out.clone().unwrap_or_else(|| PathBuf::from(name));
    let mut conds = grid(a.settings);
    if let Some(n) = a.limit {
        conds.truncate(n);
    }
    let ocp = ocp_of(a.settings, &ac);
    let old = match &a.from {
        Some(f) => Some(Atlas::load(f, &ac.aircraft(), ocp.nodes)?),
        None => None,
    };
    let this = format!(
        "dynsoar atlas build --settings {label} --rounds {} --neighbours {}{}{}{}{}",
        a.rounds,
        a.neighbours,
        a.limit.map(|n| format!(" --limit {n}")).unwrap_or_default(),
        a.from
            .as_ref()
            .map(|f| format!(" --from {}", f.display()))
            .unwrap_or_default(),
        if a.calm_only { " --calm-only" } else { "" },
        if a.keep_earlier {
            " --keep-earlier"
        } else {
            ""
        }
    );
    let info = BuildInfo {
        settings: label.into(),
        control_rate_weight_w: ocp.control_rate_weight_w,
        tf_bounds_s: [ocp.tf_min_s, ocp.tf_max_s],
        // The whole recipe: what built the earlier atlas, then this.
        command: match &old {
            Some(o) => format!("{} && {this}", o.build.command),
            None => this,
        },
    };
    let problems: Vec<CycleProblem> = conds
        .iter()
        .map(|c| problem_of(a.settings, &ac, c))
        .collect();
    let keys: Vec<Key> = problems.iter().map(Key::of).collect();
    // The search's own seeds (every t_f band, both senses, two shapes) already include what
    // the default multistart would try.
    let set = SearchSettings {
        default_multistart: false,
        ..SearchSettings::default()
    };
    // Calm conditions are cheap and their best cycles lie in basins the t_f ladder misses
    // (a sun-facing loop): they also run the default multistart, and every calm condition
    // is searched again from an earlier atlas's entry as a warm start.
    let calm_set = SearchSettings {
        default_multistart: true,
        ..SearchSettings::default()
    };
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(a.threads.max(1))
        .build()
        .context("starting the worker threads")?;
    let t0 = std::time::Instant::now();
    let save = |best: &[Option<dynsoar::optim::CycleSolution>]| -> anyhow::Result<usize> {
        let mut atlas = Atlas::new(&ac.aircraft(), ocp.nodes, info.clone());
        for (k, b) in keys.iter().zip(best) {
            if let Some(sol) = b {
                atlas.entries.push(Entry::from_solution(*k, sol));
            }
        }
        atlas
            .save(&out)
            .with_context(|| format!("writing {}", out.display()))?;
        Ok(atlas.entries.len())
    };
    // 0. The entries of an earlier atlas, matched to the grid by their key.
    let earlier: Vec<Option<dynsoar::optim::CycleSolution>> = match (&a.from, &old) {
        (Some(f), Some(old)) => {
            let found: Vec<_> = keys
                .iter()
                .map(|k| {
                    old.entries
                        .iter()
                        .find(|e| e.key.distance(k) < 1e-6)
                        .map(|e| e.cycle())
                })
                .collect();
            eprintln!(
                "{}: {} of {} conditions found",
                f.display(),
                found.iter().filter(|e| e.is_some()).count(),
                keys.len()
            );
            found
        }
        _ => vec![None; keys.len()],
    };
    // 1. The exhaustive search of every condition not given, and of every calm one
    // (conditions in parallel).
    let todo = earlier
        .iter()
        .zip(&keys)
        .filter(|(e, k)| is_searched(e.is_some(), k.is_calm(), a.calm_only))
        .count();
    let pb = super::day::progress(todo as u64, "atlas search");
    let found: Vec<Option<dynsoar::optim::CycleSolution>> =
        pool.install(|| {
            problems
                .par_iter()
                .zip(conds.par_iter())
                .zip(earlier.par_iter())
                .zip(keys.par_iter())
                .map(|(((p, c), old), k)| {
                    let calm = k.is_calm();
                    if !is_searched(old.is_some(), calm, a.calm_only) {
                        return old.clone();
                    }
                    let warm: Vec<&dynsoar::optim::CycleSolution> = old.iter().collect();
                    let r = search_cycle(p, &warm, if calm { &calm_set } else { &set });
                    pb.inc(1);
                    match r {
                        Ok(mut o) => {
                            // Never worse than the earlier entry.
                            if let Some(e) = old {
                                let better = o
                                    .best
                                    .as_ref()
                                    .is_some_and(|b| b.avg_net_power_w > e.avg_net_power_w);
                                if !better {
                                    o.best = Some(e.clone());
                                    o.best_label = "earlier atlas".into();
                                }
                            }
                            say(
                                &pb,
                                format!(
                            "{:>6.0} s  day {:3.0} hour {:4.1} from {:3.0} deg  V20 {:4.1}  p {:.2}: {}",
                            t0.elapsed().as_secs_f64(),
                            c.day,
                            c.hour,
                            c.wind_from_deg,
                            c.v20_mps,
                            c.exponent,
                            o.best.as_ref().map_or("no valid cycle".to_string(), |b| format!(
                                "{:+.2} W t_f {:.1} s ({})",
                                b.avg_net_power_w, b.tf_s, o.best_label
                            ))
                        ),
                            );
                            o.best
                        }
                        Err(e) => {
                            say(&pb, format!("hour {:4.1}: {e}", c.hour));
                            old.clone()
                        }
                    }
                })
                .collect()
        });
    pb.finish_and_clear();
    let mut best = found;
    save(&best)?;
    // 2. Continuation: every condition re-solved warm from its nearest conditions' best
    // cycles, in rounds, until none improves.
    if a.rounds > 0 {
        // Neighbours by the distance of their nearest image under the problem's symmetries
        // (a condition's own mirror image included); a calm condition continues from the
        // nearest image of every other calm condition (a one-parameter family: the sun's
        // elevation), so a better basin found at one elevation reaches them all.
        let keys = &keys;
        let neighbours: Vec<Vec<(usize, Symmetry)>> = (0..keys.len())
            .map(|i| {
                if is_kept(
                    earlier[i].is_some(),
                    keys[i].is_calm(),
                    a.calm_only,
                    a.keep_earlier,
                ) {
                    return Vec::new();
                }
                let mut d: Vec<(f64, usize, Symmetry)> = (0..keys.len())
                    .flat_map(|j| {
                        keys[j]
                            .symmetries_to(&keys[i])
                            .into_iter()
                            .filter(move |s| j != i || !s.is_identity())
                            .map(move |s| (keys[i].distance(&keys[j].mapped(&s)), j, s))
                    })
                    .collect();
                d.sort_by(|x, y| x.0.total_cmp(&y.0));
                if keys[i].is_calm() {
                    let mut seen = vec![false; keys.len()];
                    let mut out = Vec::new();
                    for (_, j, s) in d {
                        if keys[j].is_calm() && !std::mem::replace(&mut seen[j], true) {
                            out.push((j, s));
                        }
                    }
                    out
                } else {
                    d.into_iter()
                        .take(a.neighbours)
                        .map(|(_, j, s)| (j, s))
                        .collect()
                }
            })
            .collect();
        let pb = super::day::progress((problems.len() * a.rounds) as u64, "atlas continuation");
        let n = pool.install(|| {
            continuation(&problems, &neighbours, &mut best, &set, a.rounds, &|| {
                pb.inc(1)
            })
        });
        pb.finish_and_clear();
        eprintln!("continuation: {n} improvements");
    }
    let n = save(&best)?;
    println!(
        "{}: {} entries of {} conditions in {:.0} s",
        out.display(),
        n,
        conds.len(),
        t0.elapsed().as_secs_f64()
    );
    Ok(())
}

#[cfg(test)]
mod tests {
    #![allow(clippy::expect_used)]
    use super::*;

    #[test]
    fn calm_only_searches_the_calm_conditions_and_keeps_every_other_entry() {
        // Calm: always searched (from the earlier entry when there is one).
        assert!(is_searched(true, true, true));
        assert!(is_searched(false, true, true));
        assert!(is_searched(true, true, false));
        // Windy: an earlier entry is kept; a missing one is searched unless calm-only.
        assert!(!is_searched(true, false, false));
        assert!(is_searched(false, false, false));
        assert!(!is_searched(false, false, true));
        assert!(!is_searched(true, false, true));
    }

    #[test]
    fn keep_earlier_continues_only_the_new_and_the_calm_conditions() {
        // Calm: always continued.
        for (has, calm_only, keep) in [
            (true, false, true),
            (true, true, false),
            (false, false, false),
        ] {
            assert!(!is_kept(has, true, calm_only, keep));
        }
        // Wind: an earlier entry is kept with --keep-earlier, every one with --calm-only.
        assert!(is_kept(true, false, false, true));
        assert!(!is_kept(false, false, false, true));
        assert!(is_kept(false, false, true, false));
        assert!(!is_kept(true, false, false, false));
    }

    #[test]
    fn the_calm_suns_span_three_intensities_and_stay_above_the_horizon() {
        let ac = aircraft::load_or_default(None).expect("embedded aircraft");
        for s in [AtlasSettings::Companion, AtlasSettings::Paper] {
            let calm: Vec<CycleProblem> = grid(s)
                .iter()
                .filter(|c| c.v20_mps == 0.0 && c.hour != NIGHT_HOUR)
                .map(|c| problem_of(s, &ac, c))
                .collect();
            assert!(calm.iter().all(|p| p.sun_dir[2] > 0.0));
            let i1: Vec<f64> = calm.iter().map(|p| p.i1_w).collect();
            let (lo, hi) = i1
                .iter()
                .fold((f64::INFINITY, 0.0f64), |(l, h), &v| (l.min(v), h.max(v)));
            // Aphelion to near the perihelion: about 7 % apart (eq. 2's eccentricity factor).
            assert!(hi / lo > 1.06 && hi / lo < 1.08, "{lo} {hi}");
            // The windy conditions: day 180 only.
            assert!(grid(s).iter().all(|c| c.day == 180.0 || c.v20_mps == 0.0));
        }
    }
}
