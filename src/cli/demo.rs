//! `dynsoar demo`: a whole simulated flight on embedded defaults. It starts the SITL plant
//! (`dynsoar-sitl`, beside this executable) and the companion on loopback UDP at speed-up,
//! switches the autopilot to GUIDED as a ground station would, shows progress, and ends
//! with the flight summary, the tlogs and a PNG of the energy and height history.

use crate::cli::companion::{free_udp_port, start_sitl};
use crate::cli::log;
use anyhow::Context;
use dynsoar::config::{aircraft, companion as ccfg};
use dynsoar::runtime::companion::{self, tap::Tap, Options, PLANE_MODE_GUIDED};
#[cfg(feature = "plot")]
use mavlink::dialects::ardupilotmega::MavMessage as M;
#[cfg(feature = "plot")]
use plotters::prelude::*;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

/// Arguments of `dynsoar demo`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// SITL scenario (default: the paper's dusk case, params/sitl/paper_dusk.toml).
    #[arg(long)]
    pub scenario: Option<PathBuf>,
    /// Simulated seconds per wall second (the tracking degrades above about 10x on a busy
    /// 2-core machine).
    #[arg(long, default_value_t = 10.0)]
    pub speedup: f64,
    /// Seconds of simulated flight.
    #[arg(long, default_value_t = 400.0)]
    pub duration: f64,
    /// Companion settings file (default: the embedded params/companion/default.toml).
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Output directory for the tlogs and the PNG.
    #[arg(long, default_value = "dynsoar-demo")]
    pub out: PathBuf,
}

/// Run.
pub fn run(args: Args) -> anyhow::Result<()> {
    crate::cli::companion::init_tracing();
    let scenario = args
        .scenario
        .clone()
        .unwrap_or_else(|| dynsoar::config::repo_params_dir().join("sitl/paper_dusk.toml"));
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("cannot create {}", args.out.display()))?;
    let port = free_udp_port()?;
    let sitl_tlog = args.out.join("sitl.tlog");
    let mut sitl = start_sitl(&scenario, args.speedup, port, Some(&sitl_tlog))?;
    let tap = Tap::start(format!("127.0.0.1:{port}").parse()?)?;
    tap.set_record(false);
    let opts = Options {
        connect: format!("udpout:127.0.0.1:{}", tap.companion_port()),
        aircraft: aircraft::load_or_default(None)?,
        config: ccfg::load_or_default(args.config.as_deref())?,
        tlog_dir: Some(args.out.clone()),
        engage: true,
        signing: None,
        max_wall_s: Some(args.duration / args.speedup.max(0.1) * 3.0 + 120.0),
        max_flight_s: Some(args.duration),
        plan_cache: Some(crate::cli::companion::shipped_cache(&args.out)?),
        status_every_s: None,
    };
    println!(
        "dynsoar demo: {} at {}x, {} s of flight; SITL on udp 127.0.0.1:{port}",
        scenario.display(),
        args.speedup,
        args.duration
    );
    let rt = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()?;
    let (ptx, prx) = tokio::sync::watch::channel(companion::Snapshot::default());
    let handle = rt.spawn(companion::run(opts, Some(ptx)));
    let bar = indicatif::ProgressBar::new(args.duration as u64);
    bar.set_style(
        indicatif::ProgressStyle::with_template("{bar:40} {pos:>4}/{len} s flight  {msg}")
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
    );
    let mut guided_at: Option<Instant> = None;
    let names = ["no link", "idle", "planning", "no gain", "ready", "ENGAGED"];
    while !handle.is_finished() {
        std::thread::sleep(Duration::from_millis(200));
        if let Some(why) = sitl.exited() {
            handle.abort();
            anyhow::bail!("dynsoar-sitl exited during the flight ({why})");
        }
        let s = *prx.borrow();
        if s.state >= 1
            && guided_at
                .map(|t| t.elapsed().as_secs_f64() > 5.0)
                .unwrap_or(true)
        {
            // Ask for GUIDED (again every 5 s until it sticks), as a ground station would.
            if s.state == 1 || guided_at.is_none() {
                tap.set_mode(1, PLANE_MODE_GUIDED);
            }
            guided_at = Some(Instant::now());
        }
        bar.set_position(s.flight_s.clamp(0.0, args.duration) as u64);
        bar.set_message(format!(
            "{:<8} h {:5.1} m  cycles {:3}  battery used {:6.1} kJ",
            names.get(s.state as usize).unwrap_or(&"?"),
            s.h_m,
            s.cycles,
            s.consumed_j * 1e-3
        ));
    }
    bar.finish();
    let summary = rt.block_on(handle).context("companion task")??;
    println!("\n{}", companion::format_summary(&summary));
    if let Some(t) = &summary.tlog {
        let bytes = std::fs::read(t)?;
        println!("\nflight summary from {}:", t.display());
        print!("{}", log::format(&log::summarise(&bytes)));
        let png = args.out.join("flight.png");
        match plot_history(&bytes, &png) {
            Ok(()) => println!("plot: {}", png.display()),
            Err(e) => eprintln!("warning: no plot: {e}"),
        }
    }
    println!("SITL tlog: {}", sitl_tlog.display());
    Ok(())
}

/// Height and battery energy over flight time from a tlog, with the engaged spans shaded.
#[cfg(feature = "plot")]
pub fn plot_history(tlog: &[u8], png: &Path) -> anyhow::Result<()> {
    let recs = dynsoar::runtime::tlog::read_records(tlog);
    let mut boot0 = None;
    let mut t = 0.0f64;
    let (mut h, mut e, mut eng) = (Vec::new(), Vec::new(), Vec::new());
    let mut engaged_since: Option<f64> = None;
    for (_, frame) in &recs {
        for (_, _, msg) in dynsoar::runtime::companion::tap::decode_frames(frame) {
            match msg {
                Some(M::GLOBAL_POSITION_INT(g)) => {
                    let b = g.time_boot_ms as f64 * 1e-3;
                    t = b - *boot0.get_or_insert(b);
                    h.push((t, g.relative_alt as f64 * 1e-3));
                }
                // Instance 0 is the battery; `energy_consumed` (hJ) is net of charging, so it
                // turns negative when the sun charges more than the motor draws. -1 means "not
                // provided" (MAVLink).
                Some(M::BATTERY_STATUS(b)) if b.id == 0 && b.energy_consumed != -1 => {
                    e.push((t, -(b.energy_consumed as f64) * 100.0 / 3600.0));
                }
                Some(M::NAMED_VALUE_FLOAT(n)) if n.name.to_str().unwrap_or("") == "DS_STATE" => {
                    let on = n.value.round() as i32 == 5;
                    match (on, engaged_since) {
                        (true, None) => engaged_since = Some(t),
                        (false, Some(t0)) => {
                            eng.push((t0, t));
                            engaged_since = None;
                        }
                        _ => {}
                    }
                }
                _ => {}
            }
        }
    }
    if let Some(t0) = engaged_since {
        eng.push((t0, t));
    }
    let tmax = t.max(1.0);
    let root = BitMapBackend::new(png, (1100, 760)).into_drawing_area();
    root.fill(&WHITE)?;
    let (top, bottom) = root.split_vertically(380);
    let hmax = h.iter().map(|p| p.1).fold(10.0f64, f64::max) * 1.05;
    let mut c1 = ChartBuilder::on(&top)
        .caption("height (engaged in DS shaded)", ("sans-serif", 20))
        .margin(10)
        .x_label_area_size(30)
        .y_label_area_size(60)
        .build_cartesian_2d(0.0..tmax, 0.0..hmax)?;
    c1.configure_mesh().y_desc("h, m").draw()?;
    c1.draw_series(
        eng.iter()
            .map(|&(a, b)| Rectangle::new([(a, 0.0), (b, hmax)], GREEN.mix(0.15).filled())),
    )?;
    c1.draw_series(LineSeries::new(h.iter().copied(), BLUE.stroke_width(1)))?;
    let (e0, e1) = e
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), p| {
            (a.min(p.1), b.max(p.1))
        });
    // Always show the zero line (the energy at the start), with a margin around the curve.
    let (e0, e1) = if e0.is_finite() && e1.is_finite() {
        let (lo, hi) = (e0.min(0.0), e1.max(0.0));
        let pad = 0.05 * (hi - lo).max(0.1);
        (lo - pad, hi + pad)
    } else {
        (-0.1, 0.1)
    };
    let mut c2 = ChartBuilder::on(&bottom)
        .caption(
            "battery energy since the start (BATTERY_STATUS id 0; up = charged)",
            ("sans-serif", 20),
        )
        .margin(10)
        .x_label_area_size(40)
        .y_label_area_size(60)
        .build_cartesian_2d(0.0..tmax, e0..e1)?;
    c2.configure_mesh()
        .x_desc("flight time, s")
        .y_desc("battery energy change, Wh")
        .draw()?;
    c2.draw_series(LineSeries::new(
        [(0.0, 0.0), (tmax, 0.0)],
        BLACK.stroke_width(1),
    ))?;
    c2.draw_series(
        eng.iter()
            .map(|&(a, b)| Rectangle::new([(a, e0), (b, e1)], GREEN.mix(0.15).filled())),
    )?;
    c2.draw_series(LineSeries::new(e.iter().copied(), RED.stroke_width(2)))?;
    root.present()?;
    Ok(())
}

/// The figure of [`plot_history`], in a build without the feature `plot`: refused.
#[cfg(not(feature = "plot"))]
pub fn plot_history(_tlog: &[u8], png: &Path) -> anyhow::Result<()> {
    Err(dynsoar::mission::plot::PlotError::disabled(png).into())
}
