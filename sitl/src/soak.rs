//! A long flight in lock-step: the SITL and the companion core share one thread and one
//! virtual clock ([`dynsoar::runtime::companion::lockstep`]), so a 72-hour flight runs as
//! fast as the machine allows and no stall of the machine becomes flight time without a
//! setpoint. The companion's frames still cross loopback UDP as MAVLink 2 bytes, its tlog
//! rotates as on the board, and each plan reaches the core after the solve's measured wall
//! time of flight.
//!
//! # What is measured
//! - the lowest true height of the whole flight, and while the companion steered;
//! - the process's resident memory (the SITL and the companion together) every
//!   [`SoakOptions::sample_s`] of flight;
//! - the battery's state of charge over the days and nights;
//! - the companion's own summary (cycles, plans, energy per cycle measured against planned);
//! - the tlog files kept at the end.

use crate::{build, BuildOptions};
use anyhow::{anyhow, Result};
use dynsoar::config::companion::TlogFile;
use dynsoar::runtime::companion::lockstep::{Lockstep, SolveStats};
use dynsoar::runtime::companion::{self, Summary};
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Options of a lock-step soak.
#[derive(Debug, Clone)]
pub struct SoakOptions {
    /// Flight time, s.
    pub flight_s: f64,
    /// Companion tlog directory.
    pub tlog_dir: PathBuf,
    /// tlog rotation.
    pub tlog: TlogFile,
    /// The companion's settings file (None: the shipped default).
    pub companion_config: Option<PathBuf>,
    /// Flight seconds of plan latency per wall second of solving.
    pub latency_scale: f64,
    /// Sampling interval of memory and battery, flight s.
    pub sample_s: f64,
    /// Print a progress line every this many wall seconds (None: quiet).
    pub report_every_s: Option<f64>,
}

/// One sample of a soak.
#[derive(Debug, Clone, Copy, serde::Serialize)]
pub struct SoakSample {
    /// Flight time, s.
    pub t_s: f64,
    /// Resident memory of the process, KiB (0 where /proc is not readable).
    pub rss_kib: u64,
    /// Battery state of charge, 0-1.
    pub soc: f64,
    /// True height, m.
    pub h_m: f64,
    /// Cycles flown so far.
    pub cycles: u64,
    /// Steering?
    pub engaged: bool,
}

/// What a soak showed.
#[derive(Debug, Clone)]
pub struct SoakReport {
    /// Flight time reached, s.
    pub flight_s: f64,
    /// Wall time, s.
    pub wall_s: f64,
    /// Lowest true height of the flight, m.
    pub min_h_m: f64,
    /// Lowest true height while the companion steered, m (None: never engaged).
    pub min_h_engaged_m: Option<f64>,
    /// The companion's steering floor (`DS_HMIN`), m.
    pub h_min_m: f64,
    /// Ground contact.
    pub ground_contact: bool,
    /// Samples.
    pub samples: Vec<SoakSample>,
    /// The companion's summary.
    pub summary: Summary,
    /// Planner statistics.
    pub solves: SolveStats,
    /// tlog files kept and their total size, bytes.
    pub tlog_files: usize,
    /// Total size of the tlogs kept, bytes.
    pub tlog_bytes: u64,
    /// tlog files the companion started (1 + rotations).
    pub tlog_started: Option<u64>,
}

impl SoakReport {
    /// Memory after the first hour and at the end, KiB, and the change in per cent.
    pub fn memory_drift(&self) -> Option<(u64, u64, f64)> {
        let settled: Vec<&SoakSample> = self
            .samples
            .iter()
            .filter(|s| s.t_s >= 3600.0 && s.rss_kib > 0)
            .collect();
        let (a, b) = (settled.first()?, settled.last()?);
        let pct = 100.0 * (b.rss_kib as f64 - a.rss_kib as f64) / a.rss_kib.max(1) as f64;
        Some((a.rss_kib, b.rss_kib, pct))
    }

    /// Peak sampled memory, KiB.
    pub fn peak_rss_kib(&self) -> u64 {
        self.samples.iter().map(|s| s.rss_kib).max().unwrap_or(0)
    }

    /// Lowest and highest state of charge sampled.
    pub fn soc_range(&self) -> (f64, f64) {
        let lo = self
            .samples
            .iter()
            .map(|s| s.soc)
            .fold(f64::INFINITY, f64::min);
        let hi = self
            .samples
            .iter()
            .map(|s| s.soc)
            .fold(f64::NEG_INFINITY, f64::max);
        (lo, hi)
    }
}

/// Fly `scenario` (from GUIDED at the start, the companion engaging on its own) for
/// `o.flight_s` in lock-step.
pub fn fly(scenario: &Path, o: &SoakOptions) -> Result<SoakReport> {
    let mut setup = build(
        scenario,
        &BuildOptions {
            endpoints: vec!["udpin:127.0.0.1:0".to_string()],
            mode: Some("GUIDED".into()),
            ..BuildOptions::default()
        },
    )?;
    let resolved = crate::resolve_scenario(scenario);
    let aircraft = setup
        .sc
        .load_aircraft(&resolved)
        .map_err(|e| anyhow!("{e}"))?;
    let mut config = dynsoar::config::companion::load_or_default(o.companion_config.as_deref())
        .map_err(|e| anyhow!("{e}"))?;
    config.tlog = o.tlog.clone();
    let h_min_m = config.envelope.h_min_m;
    let peer = setup
        .sitl
        .endpoints
        .first()
        .and_then(|e| e.local_addr())
        .ok_or_else(|| anyhow!("the SITL endpoint has no local address"))?;
    let opts = companion::Options {
        connect: format!("udpout:{peer}"),
        aircraft,
        config,
        tlog_dir: Some(o.tlog_dir.clone()),
        engage: true,
        signing: None,
        max_wall_s: None,
        max_flight_s: Some(o.flight_s),
        plan_cache: None,
        status_every_s: None,
    };
    let (mut ls, warns) = Lockstep::new(opts, peer)?;
    for w in warns {
        eprintln!("warning: {w}");
    }
    ls.latency_scale = o.latency_scale;
    let sitl = &mut setup.sitl;
    let wall0 = Instant::now();
    let mut next_sample = 0.0;
    let mut next_report = o
        .report_every_s
        .map(|s| wall0 + std::time::Duration::from_secs_f64(s));
    let mut samples = Vec::new();
    let mut min_h_engaged: Option<f64> = None;
    loop {
        sitl.step();
        let t = sitl.plant.t_s;
        ls.advance(t);
        let h = sitl.plant.state.h_m;
        if ls.engaged() {
            min_h_engaged = Some(min_h_engaged.map_or(h, |m: f64| m.min(h)));
        }
        if t + 1e-9 >= next_sample {
            next_sample += o.sample_s.max(1.0);
            let b = &sitl.plant.battery;
            samples.push(SoakSample {
                t_s: t,
                rss_kib: dynsoar::runtime::proc_status_kib("VmRSS:").unwrap_or(0),
                soc: b.energy_j / b.capacity_j.max(1.0),
                h_m: h,
                cycles: ls.core().snapshot(ls.clock(t)).cycles,
                engaged: ls.engaged(),
            });
        }
        if let (Some(due), Some(every)) = (next_report, o.report_every_s) {
            if Instant::now() >= due {
                next_report = Some(due + std::time::Duration::from_secs_f64(every));
                let last = samples.last().copied();
                eprintln!(
                    "[{:6.0} s wall] flight {:6.2} h, {}, RSS {:.1} MiB, SOC {:.2}, cycles {}, lowest {:.2} m ({} engaged), {} plans",
                    wall0.elapsed().as_secs_f64(),
                    t / 3600.0,
                    ls.core().describe(),
                    last.map_or(0.0, |s| s.rss_kib as f64 / 1024.0),
                    last.map_or(f64::NAN, |s| s.soc),
                    last.map_or(0, |s| s.cycles),
                    sitl.min_h_m,
                    min_h_engaged.map_or("-".into(), |m| format!("{m:.2} m")),
                    ls.solves.solves,
                );
            }
        }
        if sitl.plant.ground.is_some() || ls.done(t) || t >= o.flight_s {
            break;
        }
    }
    let t_end = sitl.plant.t_s;
    let solves = ls.solves;
    let tlog_started = ls.tlog_files_started();
    let summary = ls.finish(t_end);
    let files = dynsoar::runtime::tlog::tlog_files(&o.tlog_dir, "companion").unwrap_or_default();
    let tlog_bytes = files
        .iter()
        .filter_map(|p| std::fs::metadata(p).ok())
        .map(|m| m.len())
        .sum();
    Ok(SoakReport {
        flight_s: t_end,
        wall_s: wall0.elapsed().as_secs_f64(),
        min_h_m: sitl.min_h_m,
        min_h_engaged_m: min_h_engaged,
        h_min_m,
        ground_contact: sitl.plant.ground.is_some(),
        samples,
        summary,
        solves,
        tlog_files: files.len(),
        tlog_bytes,
        tlog_started,
    })
}
