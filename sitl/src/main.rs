//! `dynsoar-sitl`: the library's solar glider (eq. 7 dynamics, eq. 1 wind shear, NREL SPA
//! sun, eqs. 22-25 panels, eq. 8 battery) behind a minimal ArduPlane-like autopilot that
//! speaks MAVLink 2 over UDP (sysid 1, compid 1).
//!
//! ```text
//! dynsoar-sitl --scenario params/sitl/paper_dusk.toml --speedup 10 --tlog run.tlog
//! dynsoar-sitl bench
//! ```
//!
//! Modules: [`plant`] (physics), [`autopilot`] (modes, guided overrides, navigation),
//! [`vehicle`] (the MAVLink side: streams, commands, parameters, routing, tlog),
//! [`link`] (UDP endpoints and fault injection).

mod autopilot;
mod link;
mod plant;
mod vehicle;

use anyhow::{anyhow, Context, Result};
use clap::{Args, Parser, Subcommand};
use dynsoar::config::scenario::{self, LinkFaultFile, ScenarioFile};
use dynsoar::runtime::tlog::TlogWriter;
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
QGroundControl: automatic) and a companion to udpin:127.0.0.1:14555 (the companion uses udpout:127.0.0.1:14555).",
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
    /// Measure the plant's real-time factor with and without MAVLink traffic.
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
    /// Override the starting mode (e.g. GUIDED).
    #[arg(long)]
    mode: Option<String>,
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

/// Largest wall-clock lag behind the `--speedup` schedule that is caught up by running
/// steps back to back; beyond it the schedule slips (reported as `wall_slip_s`).
const MAX_LAG: Duration = Duration::from_millis(5);

/// Options of the benchmark.
#[derive(Args, Debug, Clone)]
struct BenchArgs {
    /// Scenario file.
    #[arg(long, default_value = "params/sitl/paper_dusk.toml")]
    scenario: PathBuf,
    /// Simulated seconds per measurement.
    #[arg(long, default_value_t = 600.0)]
    seconds: f64,
}

fn main() {
    let cli = Cli::parse();
    let r = match cli.cmd {
        Some(Cmd::Bench(b)) => bench(&b),
        None => run(&cli.run),
    };
    if let Err(e) = r {
        eprintln!("dynsoar-sitl: error: {e:#}");
        std::process::exit(2);
    }
}

/// Find the scenario: as given, else under the repository's `params/` (so the defaults work
/// from any directory).
fn resolve_scenario(p: &Path) -> PathBuf {
    if p.exists() {
        return p.to_path_buf();
    }
    let repo = dynsoar::config::repo_params_dir();
    let rel = p.strip_prefix("params").unwrap_or(p);
    let alt = repo.join(rel);
    if alt.exists() {
        alt
    } else {
        p.to_path_buf()
    }
}

/// Everything built from a scenario.
struct Setup {
    sc: ScenarioFile,
    sitl: vehicle::Sitl,
}

fn build(
    path: &Path,
    endpoint_specs: &[String],
    fault_specs: &[String],
    seed: Option<u64>,
    mode: Option<&str>,
    tlog: Option<&Path>,
) -> Result<Setup> {
    let path = resolve_scenario(path);
    let mut sc = scenario::load(&path).map_err(|e| anyhow!("{e}"))?;
    if let Some(m) = mode {
        if dynsoar::runtime::mav::PlaneMode::from_name(m).is_none() {
            return Err(anyhow!("--mode `{m}` is not an ArduPlane mode name"));
        }
        sc.autopilot.mode = m.to_string();
    }
    let af = sc.load_aircraft(&path).map_err(|e| anyhow!("{e}"))?;
    let seed = seed.unwrap_or(sc.sim.seed);
    let plant = plant::Plant::new(&sc, &af.aircraft(), af.power_system.battery_wh, seed);
    let ap = autopilot::Autopilot::new(&sc.autopilot, &plant);
    let mut endpoints = Vec::new();
    for spec in endpoint_specs {
        endpoints.push(link::Endpoint::open(spec).map_err(|e| anyhow!(e))?);
    }
    let mut faults: Vec<LinkFaultFile> = sc.link.clone();
    for f in fault_specs {
        let lf = link::parse_fault_spec(f).map_err(|e| anyhow!(e))?;
        faults.retain(|x| x.endpoint != lf.endpoint);
        faults.push(lf);
    }
    for f in &faults {
        let n = endpoints.len();
        let ep = endpoints.get_mut(f.endpoint).ok_or_else(|| {
            anyhow!(
                "fault injection names endpoint {} but there are only {n} endpoints",
                f.endpoint
            )
        })?;
        ep.set_faults(link::Faults::from_file(f), f.seed ^ seed.rotate_left(7));
    }
    let tlog = match tlog {
        Some(p) => {
            Some(TlogWriter::create(p).with_context(|| format!("creating tlog {}", p.display()))?)
        }
        None => None,
    };
    let sitl = vehicle::Sitl::new(plant, ap, endpoints, tlog);
    Ok(Setup { sc, sitl })
}

/// The end-of-run summary.
fn summary(s: &vehicle::Sitl, sc: &ScenarioFile, wall_s: f64) -> serde_json::Value {
    let p = &s.plant;
    let links: Vec<serde_json::Value> = s
        .endpoints
        .iter()
        .map(|e| {
            serde_json::json!({
                "spec": e.spec,
                "local_addr": e.local_addr().map(|a| a.to_string()),
                "stats": e.stats,
            })
        })
        .collect();
    serde_json::json!({
        "scenario": sc.name,
        "sim_time_s": p.t_s,
        "wall_time_s": wall_s,
        "real_time_factor": if wall_s > 0.0 { p.t_s / wall_s } else { 0.0 },
        "mode": s.ap.mode.name(),
        "armed": s.ap.armed,
        "final": {
            "v_mps": p.state.v_mps,
            "h_m": p.state.h_m,
            "gamma_deg": p.state.gamma_rad.to_degrees(),
            "roll_deg": p.roll_rad.to_degrees(),
            "north_east_m": p.north_east_m(),
        },
        "energy": {
            "battery_start_j": p.battery_start_j,
            "battery_end_j": p.battery.energy_j,
            "battery_capacity_j": p.battery.capacity_j,
            "battery_spilled_j": p.battery.spilled_j,
            "mechanical_start_j": p.mech_start_j,
            "mechanical_end_j": p.mechanical_energy_j(),
            "integrals": p.totals,
        },
        "ground_contact": p.ground,
        "input": s.counters,
        "autopilot": s.ap.counters,
        "frames_sent": s.frames_sent,
        "statustexts": s.statustexts,
        "links": links,
    })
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
        &specs,
        &a.faults,
        a.seed,
        a.mode.as_deref(),
        a.tlog.as_deref(),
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
    let mut slipped = Duration::ZERO;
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
        sitl.poll_inputs();
        let cmd = sitl.ap.update(&sitl.plant);
        sitl.plant.step(&cmd);
        steps += 1;
        sitl.after_step();
        if a.plot.is_some() && sitl.plant.t_s >= next_sample_s {
            next_sample_s += 0.5;
            history.push(&sitl.plant);
        }
        if a.speedup > 0.0 {
            let due = Duration::from_secs_f64(sitl.plant.t_s / a.speedup) + slipped;
            let el = wall0.elapsed();
            if due > el {
                std::thread::sleep((due - el).min(Duration::from_millis(20)));
            } else if el - due > MAX_LAG {
                // Fell behind (the machine was busy): slip the schedule instead of running
                // the backlog flat out, which would starve a companion of reaction time.
                slipped += el - due - MAX_LAG;
            }
        }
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
    s["wall_slip_s"] = serde_json::json!(slipped.as_secs_f64());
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
    let n = (b.seconds * 100.0).round().max(1.0) as u64;
    // 1. Plant + autopilot only.
    let Setup { mut sitl, .. } = build(&b.scenario, &[], &[], None, Some("LOITER"), None)?;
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
        &b.scenario,
        &[
            format!("udpout:{sink_addr}"),
            "udpin:127.0.0.1:0".to_string(),
        ],
        &[],
        None,
        Some("GUIDED"),
        Some(&tlog_path),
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
        sitl.poll_inputs();
        let cmd = sitl.ap.update(&sitl.plant);
        sitl.plant.step(&cmd);
        sitl.after_step();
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
        b.seconds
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
            "sim_s": b.seconds,
            "rtf_plant": rtf_plain,
            "rtf_mavlink": rtf_mav,
            "frames_out": frames,
            "frames_in": received,
        })
    );
    Ok(())
}
