//! `dynsoar-sitl` as a library: the library's solar glider (eq. 7 dynamics, eq. 1 wind
//! shear, NREL SPA sun, eqs. 22-25 panels, eq. 8 battery) behind a minimal ArduPlane-like
//! autopilot that speaks MAVLink 2 over UDP (sysid 1, compid 1), so tests and benches can fly
//! the plant and the autopilot in-process.
//!
//! Modules: [`plant`] (physics), [`sensors`] (what the autopilot measures: noise, baro drift,
//! the EKF-like wind estimate, the rangefinder), [`autopilot`] (modes, guided overrides,
//! attitude limits, navigation), [`vehicle`] (the MAVLink side: streams, commands,
//! parameters, routing, tlog), [`link`] (UDP endpoints and fault injection), [`runner`]
//! (scenario flights with the companion and their report).
//!
//! ```no_run
//! # fn main() -> anyhow::Result<()> {
//! let path = std::path::Path::new("params/sitl/paper_dusk.toml");
//! let mut s = dynsoar_sitl::build(path, &dynsoar_sitl::BuildOptions::default())?;
//! for _ in 0..1000 {
//!     s.sitl.step();
//! }
//! # Ok(()) }
//! ```

pub mod autopilot;
pub mod link;
pub mod plant;
pub mod runner;
pub mod sensors;
pub mod soak;
pub mod vehicle;

use anyhow::{anyhow, Context, Result};
use dynsoar::config::scenario::{self, LinkFaultFile, ScenarioFile};
use dynsoar::runtime::tlog::TlogWriter;
use std::path::{Path, PathBuf};

/// Find the scenario: as given, else under the repository's `params/` (so the defaults work
/// from any directory).
pub fn resolve_scenario(p: &Path) -> PathBuf {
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
pub struct Setup {
    /// The scenario as loaded (after the overrides).
    pub sc: ScenarioFile,
    /// The simulation.
    pub sitl: vehicle::Sitl,
}

/// Overrides and wiring of one simulation.
#[derive(Debug, Clone, Default)]
pub struct BuildOptions {
    /// MAVLink endpoints (`udpin:HOST:PORT`, `udpout:HOST:PORT`); none = no network.
    pub endpoints: Vec<String>,
    /// Fault specs (`INDEX:loss=...`), replacing the scenario's entry for that endpoint.
    pub faults: Vec<String>,
    /// Seed instead of the scenario's `[sim] seed`.
    pub seed: Option<u64>,
    /// Starting mode instead of the scenario's `[autopilot] mode`.
    pub mode: Option<String>,
    /// Switch to GUIDED at this simulated time, s (instead of the scenario's
    /// `[autopilot] guided_after_s`).
    pub guided_after_s: Option<f64>,
    /// WIND message source instead of the scenario's `[sensors] wind`.
    pub wind_message: Option<scenario::WindMessage>,
    /// Record every message in and out to this tlog.
    pub tlog: Option<PathBuf>,
}

/// Load a scenario (resolved with [`resolve_scenario`]), apply the overrides and build the
/// simulation.
pub fn build(path: &Path, o: &BuildOptions) -> Result<Setup> {
    let path = resolve_scenario(path);
    let mut sc = scenario::load(&path).map_err(|e| anyhow!("{e}"))?;
    if let Some(m) = &o.mode {
        if dynsoar::runtime::mav::PlaneMode::from_name(m).is_none() {
            return Err(anyhow!("--mode `{m}` is not an ArduPlane mode name"));
        }
        sc.autopilot.mode = m.to_string();
    }
    if let Some(t) = o.guided_after_s {
        if !(t >= 0.0 && t.is_finite()) {
            return Err(anyhow!("--guided-after must be >= 0 simulated seconds"));
        }
        sc.autopilot.guided_after_s = Some(t);
    }
    if let Some(w) = o.wind_message {
        sc.sensors.wind = w;
    }
    build_from(sc, &path, o)
}

/// Build the simulation from an already loaded (and possibly edited) scenario; `path` is
/// where it came from (for the aircraft file).
pub fn build_from(sc: ScenarioFile, path: &Path, o: &BuildOptions) -> Result<Setup> {
    sc.validate(path).map_err(|e| anyhow!("{e}"))?;
    let af = sc.load_aircraft(path).map_err(|e| anyhow!("{e}"))?;
    let seed = o.seed.unwrap_or(sc.sim.seed);
    let plant = plant::Plant::new(&sc, &af.aircraft(), af.power_system.battery_wh, seed);
    let ap = autopilot::Autopilot::new(&sc.autopilot, &plant);
    let sensors = sensors::Sensors::new(&sc.sensors, seed);
    let mut endpoints = Vec::new();
    for spec in &o.endpoints {
        endpoints.push(link::Endpoint::open(spec).map_err(|e| anyhow!(e))?);
    }
    let mut faults: Vec<LinkFaultFile> = sc.link.clone();
    for f in &o.faults {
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
    let tlog = match &o.tlog {
        Some(p) => {
            Some(TlogWriter::create(p).with_context(|| format!("creating tlog {}", p.display()))?)
        }
        None => None,
    };
    let sitl = vehicle::Sitl::new(plant, ap, sensors, endpoints, tlog);
    Ok(Setup { sc, sitl })
}

/// The end-of-run summary (JSON).
pub fn summary(s: &vehicle::Sitl, sc: &ScenarioFile, wall_s: f64) -> serde_json::Value {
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
        "min_h_m": s.min_h_m,
        "ground_contact": p.ground,
        "input": s.counters,
        "autopilot": s.ap.counters,
        "frames_sent": s.frames_sent,
        "statustexts": s.statustexts,
        "links": links,
    })
}
