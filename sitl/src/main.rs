//! `dynsoar-sitl`: the library's solar glider (eq. 7 dynamics, eq. 1 wind shear, NREL SPA
//! sun, eqs. 22-25 panels, eq. 8 battery) behind a minimal ArduPlane-like autopilot that
//! speaks MAVLink 2 over UDP (sysid 1, compid 1). The simulation itself is the
//! `dynsoar_sitl` library; this is its command line.
//!
//! ```text
//! dynsoar-sitl --scenario params/sitl/paper_dusk.toml --speedup 10 --tlog run.tlog
//! dynsoar-sitl --scenario params/sitl/paper_dusk.toml --mode GUIDED
//! dynsoar-sitl bench
//! dynsoar-sitl bench scenarios
//! ```

use anyhow::{anyhow, Context, Result};
use clap::{Args, Parser, Subcommand};
use dynsoar::config::scenario::WindMessage;
use dynsoar_sitl::{build, plant, runner, summary, BuildOptions, Setup};
use mavlink::dialects::ardupilotmega::MavSeverity;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

/// Command line.
#[derive(Parser, Debug)]
#[command(
    name = "dynsoar-sitl",
    version,
    about = "SITL plant: dynsoar's solar glider model behind an ArduPlane-like MAVLink autopilot",
    long_about = "Simulates the paper's solar glider (eq. 7 point-mass dynamics in the wind shear of eq. 1, \
the NREL SPA sun at the simulated UTC time, solar panels and battery) behind a minimal autopilot that \
behaves on the wire like ArduPlane (sysid 1, compid 1, MAVLink 2): HEARTBEAT, streams, GUIDED with \
SET_ATTITUDE_TARGET, the guided loiter, parameters SIM_* and GUID_TIMEOUT.\n\n\
Connect a ground station to the default udpout:127.0.0.1:14550 (MAVProxy: --master=udpin:127.0.0.1:14550, \
QGroundControl: automatic) and a companion to udpin:127.0.0.1:14555 (the companion uses udpout:127.0.0.1:14555).\n\n\
GUIDED without a ground station: `--mode GUIDED` starts in GUIDED, `--guided-after 30` switches to GUIDED after \
30 simulated seconds (the scenario's [autopilot] mode and guided_after_s do the same). With a ground station: \
MAVProxy `mode GUIDED`, or pymavlink `m.set_mode('GUIDED')`.\n\n\
`dynsoar-sitl bench scenarios` flies every params/sitl scenario with the companion and prints a markdown table.",
    args_conflicts_with_subcommands = true
)]
struct Cli {
    #[command(subcommand)]
    cmd: Option<Cmd>,
    #[command(flatten)]
    run: RunArgs,
}

#[derive(Subcommand, Debug)]
enum Cmd {
    /// Measure the plant's real-time factor with and without MAVLink traffic
    /// (`bench scenarios`: fly the scenarios with the companion and print their table).
    Bench(BenchArgs),
}

/// Options of a simulation run.
#[derive(Args, Debug, Clone)]
struct RunArgs {
    /// Scenario file (params/sitl/*.toml).
    #[arg(long, default_value = "params/sitl/paper_dusk.toml")]
    scenario: PathBuf,
    /// Simulated seconds per wall second (0 = as fast as possible).
    #[arg(long, default_value_t = 1.0)]
    speedup: f64,
    /// MAVLink endpoint (repeatable), mavlink connection-string syntax: udpin:HOST:PORT or
    /// udpout:HOST:PORT. Default: udpout:127.0.0.1:14550 (GCS) and udpin:127.0.0.1:14555
    /// (companion).
    #[arg(long = "endpoint")]
    endpoints: Vec<String>,
    /// Record every message in and out to this tlog (timestamps: simulated UTC).
    #[arg(long)]
    tlog: Option<PathBuf>,
    /// Stop after this many simulated seconds (default: run until Ctrl-C).
    #[arg(long)]
    duration: Option<f64>,
    /// Write the end-of-run summary (JSON) to this file as well as to stdout.
    #[arg(long)]
    summary_json: Option<PathBuf>,
    /// Fault injection on an endpoint, e.g. `1:loss=0.2,latency_ms=50,duplicate=0.01,corrupt=0.05,seed=3`
    /// (repeatable; overrides the scenario's [[link]] entry for that endpoint).
    #[arg(long = "fault")]
    faults: Vec<String>,
    /// Override the scenario's [sim] seed.
    #[arg(long)]
    seed: Option<u64>,
    /// Start in this ArduPlane mode instead of the scenario's `[autopilot] mode`: GUIDED
    /// lets a companion steer at once, without a ground station (MANUAL, CIRCLE, STABILIZE,
    /// FBWA, FBWB, CRUISE, AUTO, RTL, LOITER, GUIDED).
    #[arg(long)]
    mode: Option<String>,
    /// Switch to GUIDED after this many simulated seconds, as a ground station would
    /// (instead of the scenario's `[autopilot] guided_after_s`).
    #[arg(long, value_name = "SECONDS")]
    guided_after: Option<f64>,
    /// What WIND reports instead of the scenario's `[sensors] wind`: `exact` (the wind at the
    /// aircraft) or `ekf` (a lagged estimate that ignores height, lag `[sensors] wind_lag_s`).
    #[arg(long, value_name = "exact|ekf")]
    wind_message: Option<WindMessage>,
    /// Print nothing but the summary.
    #[arg(long)]
    quiet: bool,
    /// At exit, write PNG plots `<PREFIX>-track.png`, `<PREFIX>-height.png` and
    /// `<PREFIX>-power.png` (ground track, height and airspeed, panel/drag/battery power).
    #[arg(long, value_name = "PREFIX")]
    plot: Option<PathBuf>,
}

/// Samples for the plots, one per simulated 0.5 s.
#[derive(Default)]
struct History {
    t: Vec<f64>,
    north: Vec<f64>,
    east: Vec<f64>,
    h: Vec<f64>,
    v: Vec<f64>,
    panel_w: Vec<f64>,
    drag_w: Vec<f64>,
    battery_w: Vec<f64>,
}

impl History {
    fn push(&mut self, p: &plant::Plant) {
        let [n, e] = p.north_east_m();
        self.t.push(p.t_s);
        self.north.push(n);
        self.east.push(e);
        self.h.push(p.state.h_m);
        self.v.push(p.state.v_mps);
        self.panel_w.push(p.now.panel_w);
        self.drag_w.push(p.now.drag_w);
        self.battery_w.push(p.now.battery_net_w);
    }

    fn series(x: &[f64], y: &[f64], label: &str) -> dynsoar::mission::plot::Series {
        dynsoar::mission::plot::Series::new(
            label,
            x.iter().copied().zip(y.iter().copied()).collect(),
        )
    }

    fn write(&self, prefix: &Path) -> Result<Vec<PathBuf>> {
        use dynsoar::mission::plot::lines;
        if let Some(d) = prefix.parent() {
            if !d.as_os_str().is_empty() {
                std::fs::create_dir_all(d).with_context(|| format!("creating {}", d.display()))?;
            }
        }
        let name = |suffix: &str| {
            let mut s = prefix.as_os_str().to_os_string();
            s.push(format!("-{suffix}.png"));
            PathBuf::from(s)
        };
        let track = name("track");
        lines(
            &track,
            "Ground track",
            "east of home (m)",
            "north of home (m)",
            &[Self::series(&self.east, &self.north, "track")],
        )?;
        let height = name("height");
        lines(
            &height,
            "Height and airspeed",
            "simulated time (s)",
            "m, m/s",
            &[
                Self::series(&self.t, &self.h, "height h (m)"),
                Self::series(&self.t, &self.v, "airspeed V (m/s)"),
            ],
        )?;
        let power = name("power");
        lines(
            &power,
            "Power",
            "simulated time (s)",
            "W",
            &[
                Self::series(&self.t, &self.panel_w, "panel (MPPT input)"),
                Self::series(&self.t, &self.drag_w, "drag D V"),
                Self::series(&self.t, &self.battery_w, "into the battery"),
            ],
        )?;
        Ok(vec![track, height, power])
    }
}

/// Options of the benchmark.
#[derive(Args, Debug, Clone)]
struct BenchArgs {
    /// `scenarios`: fly scenarios with the companion (default: every params/sitl file) and
    /// print the markdown table; `soak`: one long flight with the companion in lock-step
    /// (default 72 h of the dusk scenario); nothing: the real-time factor.
    what: Option<String>,
    /// Scenario file (repeatable for `bench scenarios`).
    #[arg(long)]
    scenario: Vec<PathBuf>,
    /// Simulated seconds per measurement (`bench scenarios`: per flight; default 600 for the
    /// real-time factor, 420 for scenarios).
    #[arg(long)]
    seconds: Option<f64>,
    /// `bench scenarios`: simulated seconds per wall second.
    #[arg(long, default_value_t = 8.0)]
    speedup: f64,
    /// `bench scenarios`: also write the table to this file.
    #[arg(long)]
    markdown: Option<PathBuf>,
    /// `bench scenarios`: write the companion tlogs here.
    #[arg(long)]
    tlog_dir: Option<PathBuf>,
    /// `bench scenarios`: also search the best cycle that exists in each scenario's true
    /// conditions and the autopilot's loiter it must beat (tens of seconds per scenario).
    #[arg(long)]
    best_known: bool,
    /// `bench scenarios`, `bench soak`: the companion's settings file (default: the shipped
    /// params/companion/default.toml).
    #[arg(long)]
    companion_config: Option<PathBuf>,
    /// `bench soak`: hours of flight.
    #[arg(long, default_value_t = 72.0)]
    hours: f64,
    /// `bench soak`: tlog rotation, MiB per file.
    #[arg(long, default_value_t = 4.0)]
    tlog_max_mb: f64,
    /// `bench soak`: tlog rotation, files kept.
    #[arg(long, default_value_t = 5)]
    tlog_keep: u32,
    /// `bench soak`: flight seconds of plan latency per wall second of solving (1: a plan
    /// arrives as late as on this machine in real time; 4: on a board four times slower).
    #[arg(long, default_value_t = 1.0)]
    latency_scale: f64,
    /// `bench soak`: print a progress line every this many wall seconds.
    #[arg(long, default_value_t = 60.0)]
    report_every_s: f64,
    /// `bench soak`: write the samples (flight time, RSS, SOC, height, cycles) as JSON lines.
    #[arg(long)]
    samples: Option<PathBuf>,
}

fn main() {
    let cli = Cli::parse();
    let r = match cli.cmd {
        Some(Cmd::Bench(b)) => match b.what.as_deref() {
            None => bench(&b),
            Some("scenarios") => bench_scenarios(&b),
            Some("soak") => bench_soak(&b),
            Some(w) => Err(anyhow!("unknown bench `{w}` (scenarios, soak, or nothing)")),
        },
        None => run(&cli.run),
    };
    if let Err(e) = r {
        eprintln!("dynsoar-sitl: error: {e:#}");
        std::process::exit(2);
    }
}

/// Ctrl-C / SIGTERM flag, set from a small tokio runtime on its own thread.
fn stop_flag() -> Arc<AtomicBool> {
    let flag = Arc::new(AtomicBool::new(false));
    let f = flag.clone();
    std::thread::spawn(move || {
        let Ok(rt) = tokio::runtime::Builder::new_current_thread()
            .enable_all()
            .build()
        else {
            return;
        };
        rt.block_on(async move {
            #[cfg(unix)]
            {
                use tokio::signal::unix::{signal, SignalKind};
                let Ok(mut term) = signal(SignalKind::terminate()) else {
                    return;
                };
                tokio::select! {
                    _ = tokio::signal::ctrl_c() => {},
                    _ = term.recv() => {},
                }
            }
            #[cfg(not(unix))]
            {
                let _ = tokio::signal::ctrl_c().await;
            }
            f.store(true, Ordering::SeqCst);
        });
    });
    flag
}

fn run(a: &RunArgs) -> Result<()> {
    if !(a.speedup >= 0.0 && a.speedup.is_finite()) {
        return Err(anyhow!("--speedup must be >= 0 (0 = as fast as possible)"));
    }
    if let Some(d) = a.duration {
        if !(d > 0.0 && d.is_finite()) {
            return Err(anyhow!("--duration must be > 0 simulated seconds"));
        }
    }
    let specs = if a.endpoints.is_empty() {
        vec![
            "udpout:127.0.0.1:14550".to_string(),
            "udpin:127.0.0.1:14555".to_string(),
        ]
    } else {
        a.endpoints.clone()
    };
    let Setup { sc, mut sitl } = build(
        &a.scenario,
        &BuildOptions {
            endpoints: specs,
            faults: a.faults.clone(),
            seed: a.seed,
            mode: a.mode.clone(),
            guided_after_s: a.guided_after,
            wind_message: a.wind_message,
            tlog: a.tlog.clone(),
        },
    )?;
    if !a.quiet {
        eprintln!(
            "dynsoar-sitl: scenario `{}`, {} Hz physics, speedup {}, endpoints: {}",
            sc.name,
            sc.sim.rate_hz,
            if a.speedup > 0.0 {
                format!("{}x", a.speedup)
            } else {
                "max".to_string()
            },
            sitl.endpoints
                .iter()
                .map(|e| format!(
                    "{} (local {})",
                    e.spec,
                    e.local_addr().map(|x| x.to_string()).unwrap_or_default()
                ))
                .collect::<Vec<_>>()
                .join(", ")
        );
    }
    let stop = stop_flag();
    sitl.say(
        MavSeverity::MAV_SEVERITY_INFO,
        &format!("dynsoar-sitl: scenario {}", sc.name),
    );
    let wall0 = Instant::now();
    let dt = sitl.plant.dt_s;
    let steps_total = a.duration.map(|d| (d / dt).round() as u64);
    let mut steps: u64 = 0;
    let mut last_report = Instant::now();
    let mut pacer = runner::Pacer::new(a.speedup);
    let mut history = History::default();
    let mut next_sample_s = 0.0;
    loop {
        if stop.load(Ordering::SeqCst) {
            break;
        }
        if let Some(n) = steps_total {
            if steps >= n {
                break;
            }
        }
        sitl.step();
        steps += 1;
        if a.plot.is_some() && sitl.plant.t_s >= next_sample_s {
            next_sample_s += 0.5;
            history.push(&sitl.plant);
        }
        pacer.pace(sitl.plant.t_s);
        if !a.quiet && last_report.elapsed() > Duration::from_secs(10) {
            last_report = Instant::now();
            let p = &sitl.plant;
            eprintln!(
                "dynsoar-sitl: t={:.0}s {} h={:.1}m V={:.1}m/s battery {:.1}% P_panel={:.1}W P_sun={:.1}W DV={:.1}W",
                p.t_s,
                sitl.ap.mode.name(),
                p.state.h_m,
                p.state.v_mps,
                p.battery.soc() * 100.0,
                p.now.panel_w,
                p.now.sun_w,
                p.now.drag_w
            );
        }
    }
    if let Some(w) = sitl.tlog.as_mut() {
        w.flush().context("flushing tlog")?;
    }
    if let Some(prefix) = &a.plot {
        for f in history.write(prefix)? {
            if !a.quiet {
                eprintln!("dynsoar-sitl: wrote {}", f.display());
            }
        }
    }
    let mut s = summary(&sitl, &sc, wall0.elapsed().as_secs_f64());
    s["wall_slip_s"] = serde_json::json!(pacer.slipped().as_secs_f64());
    let text = serde_json::to_string_pretty(&s)?;
    if let Some(p) = &a.summary_json {
        std::fs::write(p, &text).with_context(|| format!("writing {}", p.display()))?;
    }
    println!("{}", serde_json::to_string(&s)?);
    Ok(())
}

/// Real-time factor of the plant alone, and with the full MAVLink output (default streams to
/// a loopback endpoint, a tlog, and a stream of SET_ATTITUDE_TARGET frames fed back in).
fn bench(b: &BenchArgs) -> Result<()> {
    let seconds = b.seconds.unwrap_or(600.0);
    let scenario = b
        .scenario
        .first()
        .cloned()
        .unwrap_or_else(|| PathBuf::from("params/sitl/paper_dusk.toml"));
    let n = (seconds * 100.0).round().max(1.0) as u64;
    // 1. Plant + autopilot only.
    let Setup { mut sitl, .. } = build(
        &scenario,
        &BuildOptions {
            mode: Some("LOITER".into()),
            ..BuildOptions::default()
        },
    )?;
    let t0 = Instant::now();
    for _ in 0..n {
        let cmd = sitl.ap.update(&sitl.plant);
        sitl.plant.step(&cmd);
    }
    let wall_plain = t0.elapsed().as_secs_f64();
    let sim_plain = sitl.plant.t_s;

    // 2. With MAVLink: a GCS endpoint with default streams, plus a companion link that
    // receives everything and sends SET_ATTITUDE_TARGET at 20 Hz, and a tlog.
    let sink = std::net::UdpSocket::bind("127.0.0.1:0")?;
    sink.set_nonblocking(true)?;
    let sink_addr = sink.local_addr()?;
    let tlog_path =
        std::env::temp_dir().join(format!("dynsoar-sitl-bench-{}.tlog", std::process::id()));
    let Setup { mut sitl, .. } = build(
        &scenario,
        &BuildOptions {
            endpoints: vec![
                format!("udpout:{sink_addr}"),
                "udpin:127.0.0.1:0".to_string(),
            ],
            mode: Some("GUIDED".into()),
            tlog: Some(tlog_path.clone()),
            ..BuildOptions::default()
        },
    )?;
    let comp_addr = sitl.endpoints[1]
        .local_addr()
        .ok_or_else(|| anyhow!("no companion address"))?;
    let comp = std::net::UdpSocket::bind("127.0.0.1:0")?;
    comp.set_nonblocking(true)?;
    let mut seq = 0u8;
    let mut buf = [0u8; 2048];
    let t0 = Instant::now();
    for k in 0..n {
        if k % 5 == 0 {
            let q = dynsoar::runtime::mav::quaternion_from_euler(
                0.3 * ((k as f64) * 0.001).sin(),
                0.05,
                0.0,
            );
            let msg = dynsoar::runtime::mav::Msg::SET_ATTITUDE_TARGET(
                mavlink::dialects::ardupilotmega::SET_ATTITUDE_TARGET_DATA {
                    time_boot_ms: 0,
                    q,
                    body_roll_rate: 0.0,
                    body_pitch_rate: 0.0,
                    body_yaw_rate: 0.0,
                    thrust: 0.3,
                    target_system: 1,
                    target_component: 1,
                    type_mask:
                        mavlink::dialects::ardupilotmega::AttitudeTargetTypemask::from_bits_truncate(
                            7,
                        ),
                },
            );
            let f =
                dynsoar::runtime::mav::encode_v2(dynsoar::runtime::mav::header(1, 191, seq), &msg);
            seq = seq.wrapping_add(1);
            let _ = comp.send_to(&f, comp_addr);
        }
        sitl.step();
        while sink.recv_from(&mut buf).is_ok() {}
        while comp.recv_from(&mut buf).is_ok() {}
    }
    let wall_mav = t0.elapsed().as_secs_f64();
    let sim_mav = sitl.plant.t_s;
    let frames = sitl.frames_sent;
    let received = sitl.counters.frames_ok;
    drop(sitl);
    let _ = std::fs::remove_file(&tlog_path);
    let rtf_plain = sim_plain / wall_plain.max(1e-9);
    let rtf_mav = sim_mav / wall_mav.max(1e-9);
    println!(
        "dynsoar-sitl bench ({} simulated s per run, 100 Hz physics)",
        seconds
    );
    println!(
        "  plant + autopilot only : {:>10.0} x real time ({:.3} s wall, {:.2} us per step)",
        rtf_plain,
        wall_plain,
        wall_plain / n as f64 * 1e6
    );
    println!(
        "  with MAVLink traffic   : {:>10.0} x real time ({:.3} s wall, {} frames out, {} in, tlog on)",
        rtf_mav, wall_mav, frames, received
    );
    println!(
        "{}",
        serde_json::json!({
            "sim_s": seconds,
            "rtf_plant": rtf_plain,
            "rtf_mavlink": rtf_mav,
            "frames_out": frames,
            "frames_in": received,
        })
    );
    Ok(())
}

/// `dynsoar-sitl bench scenarios`: fly each scenario with the companion and in the
/// autopilot's loiter, print the markdown table (and the reports as JSON lines).
fn bench_scenarios(b: &BenchArgs) -> Result<()> {
    let paths = if b.scenario.is_empty() {
        runner::shipped_scenarios()?
    } else {
        b.scenario.clone()
    };
    let o = runner::FlightOptions {
        duration_s: b.seconds.unwrap_or(420.0),
        speedup: b.speedup,
        tlog_dir: b.tlog_dir.clone(),
        companion_config: b.companion_config.clone(),
        ..runner::FlightOptions::default()
    };
    let mut reports = Vec::new();
    for p in &paths {
        eprintln!(
            "dynsoar-sitl bench scenarios: flying {} ({} s at {}x)",
            p.display(),
            o.duration_s,
            o.speedup
        );
        let mut r =
            runner::fly_scenario(p, &o).with_context(|| format!("flying {}", p.display()))?;
        if b.best_known {
            eprintln!(
                "dynsoar-sitl bench scenarios: searching the best cycle of {}",
                p.display()
            );
            r.best = Some(
                runner::best_known(p, &o).with_context(|| format!("searching {}", p.display()))?,
            );
        }
        println!("{}", serde_json::to_string(&r)?);
        reports.push(r);
    }
    let table = runner::markdown(&reports);
    println!("\n{table}");
    if let Some(m) = &b.markdown {
        std::fs::write(m, &table).with_context(|| format!("writing {}", m.display()))?;
    }
    Ok(())
}

fn bench_soak(b: &BenchArgs) -> Result<()> {
    if !(b.hours > 0.0 && b.hours.is_finite()) {
        return Err(anyhow!("--hours must be a positive number of hours"));
    }
    let scenario = b
        .scenario
        .first()
        .cloned()
        .unwrap_or_else(|| PathBuf::from("params/sitl/paper_dusk.toml"));
    let dir = b.tlog_dir.clone().unwrap_or_else(|| {
        std::env::temp_dir().join(format!("dynsoar-soak-{}", std::process::id()))
    });
    let o = dynsoar_sitl::soak::SoakOptions {
        flight_s: b.hours * 3600.0,
        tlog_dir: dir.clone(),
        tlog: dynsoar::config::companion::TlogFile {
            max_file_mb: b.tlog_max_mb,
            keep_files: b.tlog_keep,
        },
        companion_config: b.companion_config.clone(),
        latency_scale: b.latency_scale,
        sample_s: 600.0,
        report_every_s: Some(b.report_every_s),
    };
    eprintln!(
        "dynsoar-sitl bench soak: {} for {} h in lock-step, tlogs in {} ({} MiB x {} files)",
        scenario.display(),
        b.hours,
        dir.display(),
        b.tlog_max_mb,
        b.tlog_keep
    );
    let r = dynsoar_sitl::soak::fly(&scenario, &o)?;
    if let Some(p) = &b.samples {
        let mut out = String::new();
        for s in &r.samples {
            out.push_str(&serde_json::to_string(s)?);
            out.push('\n');
        }
        std::fs::write(p, out).with_context(|| format!("writing {}", p.display()))?;
    }
    let s = &r.summary;
    println!(
        "flown {:.2} h in {:.0} s wall ({:.0}x); engaged {:.2} h; {} cycles; {} plans ({} solves, {:.0} s solving, longest {:.2} s); {} recoveries",
        r.flight_s / 3600.0,
        r.wall_s,
        r.flight_s / r.wall_s.max(1e-9),
        s.engaged_s / 3600.0,
        s.cycles,
        s.plans,
        r.solves.solves,
        r.solves.wall_s,
        r.solves.max_wall_s,
        s.recoveries
    );
    println!(
        "energy per cycle: planned {}, measured {}",
        s.plan_e_cycle_j.map_or("-".into(), |e| format!("{e:.0} J")),
        s.measured_e_cycle_j
            .map_or("-".into(), |e| format!("{e:.0} J"))
    );
    println!(
        "lowest true height {:.2} m; while steering {}; floor DS_HMIN {:.1} m; ground contact {}",
        r.min_h_m,
        r.min_h_engaged_m
            .map_or("-".into(), |h| format!("{h:.2} m")),
        r.h_min_m,
        if r.ground_contact { "YES" } else { "no" }
    );
    let (lo, hi) = r.soc_range();
    println!("battery state of charge {lo:.2}-{hi:.2}");
    match r.memory_drift() {
        Some((a, z, pct)) => println!(
            "RSS after 1 h {:.1} MiB, at the end {:.1} MiB ({pct:+.1} %), peak {:.1} MiB",
            a as f64 / 1024.0,
            z as f64 / 1024.0,
            r.peak_rss_kib() as f64 / 1024.0
        ),
        None => println!("RSS: fewer than two samples after the first hour"),
    }
    println!(
        "tlogs: {} files kept, {:.1} MiB in all, {} started",
        r.tlog_files,
        r.tlog_bytes as f64 / 1024.0 / 1024.0,
        r.tlog_started.map_or("-".into(), |n| n.to_string())
    );
    Ok(())
}
