//! `dynsoar bench link` and `dynsoar bench soak`: the companion in closed loop with the SITL
//! plant over a damaged link, and for a long flight at speed-up.
//!
//! Both start `dynsoar-sitl` (the binary beside this one), relay the companion's link through
//! a [`Tap`] that watches what the vehicle reports, switch the vehicle to GUIDED once it
//! speaks, and let the companion fly for a fixed flight time. They report the companion's own
//! summary (cycles, energy per cycle measured against planned, recoveries), the lowest height
//! the vehicle reported while in GUIDED, and for the soak the companion's memory over time
//! and the tlog rotation.

use anyhow::Context;
use dynsoar::config::{aircraft, companion as ccfg};
use dynsoar::runtime::companion::{self, tap::Tap, Options, Summary};
use mavlink::dialects::ardupilotmega::MavMessage as M;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use crate::cli::companion::{free_udp_port, shipped_cache, start_sitl_with};

/// Arguments of `dynsoar bench link`.
#[derive(clap::Args, Debug)]
pub struct LinkArgs {
    /// SITL scenario (default: params/sitl/paper_dusk.toml of the repository).
    #[arg(long)]
    pub scenario: Option<PathBuf>,
    /// SITL speed-up.
    #[arg(long, default_value_t = 5.0)]
    pub speedup: f64,
    /// Flight time of each run, s.
    #[arg(long, default_value_t = 300.0)]
    pub flight_s: f64,
    /// Faults on the companion's link, both directions (dynsoar-sitl --fault syntax without
    /// the endpoint index).
    #[arg(
        long,
        default_value = "loss=0.2,duplicate=0.05,corrupt=0.05,latency_ms=20,seed=7"
    )]
    pub fault: String,
    /// Keep the companion's tlogs of both runs under this directory (`clean/`, `damaged/`).
    #[arg(long)]
    pub tlog: Option<PathBuf>,
}

/// Arguments of `dynsoar bench soak`.
#[derive(clap::Args, Debug)]
pub struct SoakArgs {
    /// SITL scenario (default: params/sitl/paper_dusk.toml of the repository).
    #[arg(long)]
    pub scenario: Option<PathBuf>,
    /// Flight time, hours.
    #[arg(long, default_value_t = 72.0)]
    pub hours: f64,
    /// SITL speed-up.
    #[arg(long, default_value_t = 50.0)]
    pub speedup: f64,
    /// tlog directory (default: a fresh temporary directory).
    #[arg(long)]
    pub tlog: Option<PathBuf>,
    /// tlog rotation: MiB per file.
    #[arg(long, default_value_t = 4.0)]
    pub tlog_max_mb: f64,
    /// tlog rotation: files kept.
    #[arg(long, default_value_t = 5)]
    pub tlog_keep: u32,
    /// Print a progress line (flight hours, RSS, lowest height) every this many wall seconds.
    #[arg(long, default_value_t = 60.0)]
    pub report_every_s: f64,
}

/// What one closed-loop flight showed.
struct Flight {
    summary: Summary,
    wall_s: f64,
    /// Lowest height above home the vehicle reported while in GUIDED, m.
    min_h_guided_m: Option<f64>,
    /// Companion resident memory samples: (flight s, KiB).
    rss: Vec<(f64, u64)>,
}

fn fly(
    scenario: &Path,
    speedup: f64,
    flight_s: f64,
    fault: Option<&str>,
    tlog: Option<(PathBuf, ccfg::TlogFile)>,
    report_every_s: Option<f64>,
) -> anyhow::Result<Flight> {
    let mut config = ccfg::load_or_default(None)?;
    let tlog_dir = tlog.map(|(dir, rotation)| {
        config.tlog = rotation;
        dir
    });
    let port = free_udp_port()?;
    let mut sitl = start_sitl_with(scenario, speedup, port, None, fault)?;
    let tap = Tap::start(format!("127.0.0.1:{port}").parse()?)?;
    let opts = Options {
        connect: format!("udpout:127.0.0.1:{}", tap.companion_port()),
        aircraft: aircraft::load_or_default(None)?,
        config,
        tlog_dir,
        engage: true,
        signing: None,
        // A flight that stops progressing (a stuck link) still ends.
        max_wall_s: Some(60.0 + 3.0 * flight_s / speedup.max(0.1)),
        max_flight_s: Some(flight_s),
        plan_cache: Some(shipped_cache(&std::env::temp_dir())?),
        status_every_s: None,
    };
    let rt = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()?;
    let t0 = Instant::now();
    let handle = rt.spawn(companion::run(opts, None));
    let mut guided_seen = false;
    let mut in_guided = false;
    let mut min_h: Option<f64> = None;
    let mut last_boot_s = 0.0f64;
    let mut rss = Vec::new();
    let mut last_report = Instant::now();
    while !handle.is_finished() {
        std::thread::sleep(Duration::from_millis(200));
        if let Some(why) = sitl.exited() {
            handle.abort();
            anyhow::bail!("dynsoar-sitl exited during the flight ({why})");
        }
        for e in tap.take() {
            if e.from_companion {
                continue;
            }
            match &e.msg {
                Some(M::HEARTBEAT(h)) if e.compid == 1 => {
                    in_guided = h.custom_mode == companion::PLANE_MODE_GUIDED;
                    // As a ground station does over a lossy link: asked again at each
                    // heartbeat until the vehicle shows GUIDED once.
                    guided_seen |= in_guided;
                    if !guided_seen {
                        tap.set_mode(e.sysid, companion::PLANE_MODE_GUIDED);
                    }
                }
                Some(M::GLOBAL_POSITION_INT(p)) => {
                    last_boot_s = f64::from(p.time_boot_ms) / 1e3;
                    if in_guided {
                        let h = f64::from(p.relative_alt) / 1e3;
                        min_h = Some(min_h.map_or(h, |m: f64| m.min(h)));
                    }
                }
                _ => {}
            }
        }
        if let Some(every) = report_every_s {
            if last_report.elapsed().as_secs_f64() >= every {
                last_report = Instant::now();
                let kb = dynsoar::runtime::proc_status_kib("VmRSS:").unwrap_or(0);
                rss.push((last_boot_s, kb));
                println!(
                    "  {:7.2} h flown, {:6.0} s wall, RSS {:6.1} MiB, lowest height in GUIDED {}",
                    last_boot_s / 3600.0,
                    t0.elapsed().as_secs_f64(),
                    kb as f64 / 1024.0,
                    min_h.map_or("-".to_string(), |h| format!("{h:.2} m"))
                );
            }
        }
    }
    let summary = rt.block_on(handle).context("companion task")??;
    Ok(Flight {
        summary,
        wall_s: t0.elapsed().as_secs_f64(),
        min_h_guided_m: min_h,
        rss,
    })
}

fn per_cycle(s: &Summary) -> String {
    match (s.measured_e_cycle_j, s.plan_e_cycle_j) {
        (Some(m), Some(p)) if p.abs() > 1e-9 => {
            format!("{m:.0} J / {p:.0} J ({:+.1} %)", 100.0 * (m - p) / p.abs())
        }
        (Some(m), _) => format!("{m:.0} J / -"),
        _ => "-".into(),
    }
}

fn default_scenario(s: &Option<PathBuf>) -> PathBuf {
    s.clone()
        .unwrap_or_else(|| dynsoar::config::repo_params_dir().join("sitl/paper_dusk.toml"))
}

/// Run `dynsoar bench link`: the same flight on a clean link and on a damaged one.
pub fn bench_link(a: LinkArgs) -> anyhow::Result<()> {
    // The fault spec is checked before anything starts (the SITL would only exit).
    let scenario = default_scenario(&a.scenario);
    println!(
        "companion over a damaged link: scenario {}, {:.0} s of flight at {}x; faults `{}`",
        scenario.display(),
        a.flight_s,
        a.speedup,
        a.fault
    );
    let keep = |name: &str| {
        a.tlog
            .as_ref()
            .map(|d| (d.join(name), ccfg::TlogFile::default()))
    };
    let clean = fly(&scenario, a.speedup, a.flight_s, None, keep("clean"), None)?;
    let faulty = fly(
        &scenario,
        a.speedup,
        a.flight_s,
        Some(&a.fault),
        keep("damaged"),
        None,
    )?;
    println!();
    println!("| link | messages received | flight s | engaged s | cycles | energy per cycle, measured / planned | recoveries | values rejected | lowest height in GUIDED |");
    println!("|---|---|---|---|---|---|---|---|---|");
    for (name, f) in [("clean", &clean), ("damaged", &faulty)] {
        let s = &f.summary;
        println!(
            "| {name} | {} | {:.0} | {:.0} | {} | {} | {} | {} | {} |",
            s.received,
            s.flight_s,
            s.engaged_s,
            s.cycles,
            per_cycle(s),
            s.recoveries,
            s.rejected_values,
            f.min_h_guided_m.map_or("-".into(), |h| format!("{h:.2} m")),
        );
    }
    let floor = {
        let c = ccfg::load_or_default(None)?;
        c.envelope.h_min_m
    };
    for (name, f) in [("clean", &clean), ("damaged", &faulty)] {
        if let Some(h) = f.min_h_guided_m {
            if h < floor {
                println!("!! {name}: the vehicle went below DS_HMIN ({floor} m): {h:.2} m");
            }
        }
    }
    println!(
        "wall time: clean {:.0} s, damaged {:.0} s",
        clean.wall_s, faulty.wall_s
    );
    if let Some(d) = &a.tlog {
        println!("companion tlogs under {}", d.display());
    }
    Ok(())
}

/// Run `dynsoar bench soak`: one long flight, memory and lowest height sampled, tlogs rotated.
pub fn bench_soak(a: SoakArgs) -> anyhow::Result<()> {
    let scenario = default_scenario(&a.scenario);
    let dir = match &a.tlog {
        Some(d) => d.clone(),
        None => std::env::temp_dir().join(format!("dynsoar-soak-{}", std::process::id())),
    };
    println!(
        "soak: scenario {}, {} h of flight at {}x, tlogs in {} ({} MiB x {} files)",
        scenario.display(),
        a.hours,
        a.speedup,
        dir.display(),
        a.tlog_max_mb,
        a.tlog_keep
    );
    let f = fly(
        &scenario,
        a.speedup,
        a.hours * 3600.0,
        None,
        Some((
            dir.clone(),
            ccfg::TlogFile {
                max_file_mb: a.tlog_max_mb,
                keep_files: a.tlog_keep,
            },
        )),
        Some(a.report_every_s),
    )?;
    let s = &f.summary;
    println!(
        "flown {:.2} h in {:.0} s wall; engaged {:.2} h; {} cycles; {} plans; {} recoveries; energy per cycle {}",
        s.flight_s / 3600.0,
        f.wall_s,
        s.engaged_s / 3600.0,
        s.cycles,
        s.plans,
        s.recoveries,
        per_cycle(s)
    );
    println!(
        "lowest height in GUIDED: {}",
        f.min_h_guided_m.map_or("-".into(), |h| format!("{h:.2} m"))
    );
    // Memory: the first sample after the first hour against the last.
    let settled: Vec<&(f64, u64)> = f.rss.iter().filter(|(t, _)| *t >= 3600.0).collect();
    if let (Some(first), Some(last)) = (settled.first(), settled.last()) {
        let peak = settled.iter().map(|(_, k)| *k).max().unwrap_or(0);
        println!(
            "RSS after 1 h {:.1} MiB, at the end {:.1} MiB ({:+.1} %), peak {:.1} MiB",
            first.1 as f64 / 1024.0,
            last.1 as f64 / 1024.0,
            100.0 * (last.1 as f64 - first.1 as f64) / (first.1.max(1) as f64),
            peak as f64 / 1024.0
        );
    }
    let files = dynsoar::runtime::tlog::tlog_files(&dir, "companion").unwrap_or_default();
    let total: u64 = files
        .iter()
        .filter_map(|p| std::fs::metadata(p).ok())
        .map(|m| m.len())
        .sum();
    println!(
        "tlogs kept: {} files, {:.1} MiB in all",
        files.len(),
        total as f64 / 1024.0 / 1024.0
    );
    Ok(())
}
