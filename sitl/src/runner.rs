//! Scenario flights: a scenario flown in-process with the companion (the library's
//! `runtime::companion::run` on loopback UDP, the SITL stepped here at a speed-up), and the
//! same scenario flown without it (the autopilot's own loiter), with a report that compares
//! them.
//!
//! # What is measured (from the plant's truth, not from the companion's telemetry)
//! - **Engaged**: the companion's `DS_STATE` = 5 as the vehicle sees it pass (sim time).
//!   *Engaged at* is the first such time; *engaged after* is the fraction of the rest of the
//!   flight spent engaged.
//! - **Energy per cycle**: between consecutive `DS_CYCLE` marks, both inside one engaged
//!   span, the mechanical-equivalent net energy `E_sun - E_T + Delta(m g h + m V^2 / 2)`
//!   (eq. 8's `E_sp` plus what the cycle left in height and speed), averaged; *planned* is
//!   the mean of the companion's `DS_E_CYC` over the same cycles.
//! - **Battery per minute**: over the window from the engagement (or from
//!   [`WINDOW_START_S`] if it never engaged) to the end, the electrical energy used,
//!   `-(Delta E_battery + Delta(m g h + m V^2 / 2) / (eta_m eta_T))` per minute (the height
//!   and speed left at the end counted as stored energy). The loiter baseline is the same
//!   scenario in LOITER over the same window; the *gain* is baseline minus DS.
//! - **Min height**: the lowest true height of the whole flight; ground contact ends it.

use crate::vehicle::Sitl;
use crate::{build, BuildOptions};
use anyhow::{anyhow, Result};
use dynsoar::config::scenario::{ScenarioFile, WindMessage};
use dynsoar::physics::wind::WindProfile;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

/// Start of the battery window when the companion never engaged, simulated s.
pub const WINDOW_START_S: f64 = 60.0;
/// `DS_STATE` value of "engaged".
const DS_ENGAGED: f64 = 5.0;
/// `DS_STATE` names by value.
const STATE_NAMES: [&str; 6] = ["no link", "idle", "planning", "no gain", "ready", "engaged"];
/// Interval of the plant snapshots, simulated s.
const SNAPSHOT_S: f64 = 0.5;

/// Largest wall-clock lag behind the speed-up schedule that is caught up by running steps
/// back to back; beyond it the schedule slips.
const MAX_LAG: Duration = Duration::from_millis(5);

/// Keeps a simulation on a `speedup` schedule (simulated s per wall s; 0 = flat out). When
/// the machine falls behind, the schedule slips instead of running the backlog flat out,
/// which would starve a companion of reaction time.
pub struct Pacer {
    speedup: f64,
    wall0: Instant,
    slipped: Duration,
}

impl Pacer {
    /// Start the schedule now.
    pub fn new(speedup: f64) -> Pacer {
        Pacer {
            speedup,
            wall0: Instant::now(),
            slipped: Duration::ZERO,
        }
    }

    /// Sleep until simulated time `t_s` is due.
    pub fn pace(&mut self, t_s: f64) {
        if self.speedup.is_nan() || self.speedup <= 0.0 {
            return;
        }
        let due = Duration::from_secs_f64(t_s / self.speedup) + self.slipped;
        let el = self.wall0.elapsed();
        if due > el {
            std::thread::sleep((due - el).min(Duration::from_millis(20)));
        } else if el - due > MAX_LAG {
            self.slipped += el - due - MAX_LAG;
        }
    }

    /// How far the schedule slipped, wall time.
    pub fn slipped(&self) -> Duration {
        self.slipped
    }
}

/// One plant snapshot.
#[derive(Debug, Clone, Copy, Default)]
struct Snap {
    t_s: f64,
    battery_j: f64,
    mech_j: f64,
    sun_minus_thrust_j: f64,
}

fn snap(s: &Sitl) -> Snap {
    let p = &s.plant;
    Snap {
        t_s: p.t_s,
        battery_j: p.battery.energy_j,
        mech_j: p.mechanical_energy_j(),
        sun_minus_thrust_j: p.totals.sun_j - p.totals.thrust_j,
    }
}

/// A flight's record.
struct Record {
    snaps: Vec<Snap>,
    /// `(t, snapshot)` at each `DS_CYCLE` mark.
    cycle_marks: Vec<Snap>,
    observed: Vec<crate::vehicle::Observed>,
    min_h_m: f64,
    ground: bool,
    eta: f64,
    end_t_s: f64,
}

impl Record {
    /// Electrical energy used per minute over `[t0, end]`, J/min (see the module doc).
    fn battery_j_per_min(&self, t0: f64) -> Option<f64> {
        let a = self.snaps.iter().find(|s| s.t_s >= t0 - 1e-9)?;
        let b = self.snaps.last()?;
        let dt = b.t_s - a.t_s;
        if dt < 1.0 {
            return None;
        }
        let used = -((b.battery_j - a.battery_j) + (b.mech_j - a.mech_j) / self.eta);
        Some(used / dt * 60.0)
    }
}

/// Options of a scenario flight.
#[derive(Debug, Clone)]
pub struct FlightOptions {
    /// Simulated seconds of flight.
    pub duration_s: f64,
    /// Simulated seconds per wall second for the flight with the companion.
    pub speedup: f64,
    /// Companion settings (None: the embedded defaults).
    pub companion_config: Option<PathBuf>,
    /// Directory for the companion's tlog.
    pub tlog_dir: Option<PathBuf>,
    /// WIND source instead of the scenario's.
    pub wind_message: Option<WindMessage>,
}

impl Default for FlightOptions {
    fn default() -> Self {
        FlightOptions {
            duration_s: 420.0,
            speedup: 8.0,
            companion_config: None,
            tlog_dir: None,
            wind_message: None,
        }
    }
}

/// What one scenario gave.
#[derive(Debug, Clone, serde::Serialize)]
pub struct ScenarioReport {
    /// Scenario name.
    pub name: String,
    /// One line on the conditions.
    pub conditions: String,
    /// Simulated flight, s.
    pub flight_s: f64,
    /// First engagement, simulated s.
    pub engaged_at_s: Option<f64>,
    /// Fraction of the flight after the first engagement spent engaged.
    pub engaged_after_frac: Option<f64>,
    /// Cycles measured (complete, engaged).
    pub cycles: usize,
    /// Measured net energy per cycle, J.
    pub e_cycle_measured_j: Option<f64>,
    /// Planned `E_sp` per cycle over the same cycles, J.
    pub e_cycle_planned_j: Option<f64>,
    /// Lowest true height, m.
    pub min_h_m: f64,
    /// The aircraft touched the ground.
    pub ground_contact: bool,
    /// Start of the battery window, s.
    pub window_start_s: f64,
    /// Battery energy used per minute with the companion, J/min.
    pub ds_j_per_min: Option<f64>,
    /// The same in the autopilot's loiter, J/min.
    pub loiter_j_per_min: Option<f64>,
    /// The companion's last predicted gain over its baseline (`DS_GAIN`), W.
    pub planned_gain_w: Option<f64>,
    /// Loiter baseline, with the plant only: min height, m.
    pub loiter_min_h_m: f64,
    /// The companion's last `DS_STATE` (0 no link, 1 idle, 2 planning, 3 no gain, 4 ready,
    /// 5 engaged).
    pub last_state: Option<u8>,
    /// The companion's last STATUSTEXT.
    pub last_text: Option<String>,
    /// Wall time of the flight with the companion, s.
    pub wall_s: f64,
    /// The best cycle that exists in the scenario's true conditions against the loiter
    /// (`--best-known`; None when not searched).
    pub best: Option<ScenarioBest>,
}

/// What exists to be gained in a scenario: the best-known cycles of the companion's own cycle
/// problem posed in the scenario's true wind and sun at the start (the planner's settings and
/// the autopilot's limits, as the companion would pose them with a perfect estimate), found by
/// the exhaustive search ([`dynsoar::optim::search::search_cycle`]), and the autopilot's own
/// loiter in the same conditions ([`dynsoar::physics::loiter::loiter_power`]: its cruise speed,
/// loiter radius and height), which is what the companion must beat.
#[derive(Debug, Clone, serde::Serialize)]
pub struct ScenarioBest {
    /// Best DS cycle, average net power, W (None: no valid cycle found).
    pub ds_w: Option<f64>,
    /// Its cycle time, s.
    pub ds_tf_s: Option<f64>,
    /// Best cycle of the same problem without wind (the paper's no-DS figure), W.
    pub no_ds_w: Option<f64>,
    /// The autopilot's loiter in the same wind and sun, average net power, W (None: the
    /// circle cannot be held).
    pub loiter_w: Option<f64>,
    /// Wall time of the search, s.
    pub search_s: f64,
}

impl ScenarioBest {
    /// The best-known DS cycle's gain over the loiter, W.
    pub fn gain_w(&self) -> Option<f64> {
        Some(self.ds_w? - self.loiter_w?)
    }
}

/// Search the best cycle that exists in `path`'s true conditions with the companion settings
/// of `o` ([`ScenarioBest`]). Slow: tens of seconds per scenario.
pub fn best_known(path: &Path, o: &FlightOptions) -> Result<ScenarioBest> {
    use dynsoar::optim::search::{search_cycle, SearchSettings};
    use dynsoar::physics::loiter::{loiter_power, Loiter};
    use dynsoar::runtime::companion::planner;
    let t0 = Instant::now();
    let setup = build(path, &BuildOptions::default())?;
    let sc = &setup.sc;
    let resolved = crate::resolve_scenario(path);
    let af = sc.load_aircraft(&resolved).map_err(|e| anyhow!("{e}"))?;
    let config = dynsoar::config::companion::load_or_default(o.companion_config.as_deref())
        .map_err(|e| anyhow!("{e}"))?;
    // The planner's aircraft inside the autopilot's limits (as `limits::Envelope` tightens it).
    let ap = &sc.autopilot;
    let mut planner_ac = af.clone();
    planner_ac.bank_max_deg = af.bank_max_deg.min(ap.roll_limit_deg);
    planner_ac.v_min_mps = af.v_min_mps.max(ap.airspeed_min_mps);
    planner_ac.thrust_max_n = af.thrust_max_n * ap.throttle_max.clamp(0.0, 1.0);
    let comp = config.cycle_settings();
    let sun = setup.sitl.plant.sun();
    let wind = sc.wind_field();
    let req = planner::PlanRequest {
        aircraft: planner_ac.clone(),
        wind,
        sun,
        attenuation: 1.0,
        h_clearance_m: comp.h_clearance_m,
        air_density_kg_m3: setup.sitl.plant.model.rho_kg_m3,
        nodes: comp.nodes,
        control_rate_weight_w: comp.control_rate_weight_w,
        objective: dynsoar::optim::Objective::default(),
        max_iter: config.planner.max_iter,
        deadline: Instant::now() + Duration::from_secs(3600),
        with_no_wind: false,
        soc: 1.0,
        warm: None,
        warm_no_wind: None,
        full_search: false,
    };
    let problem = planner::problem(&req);
    let set = SearchSettings::default();
    let best_of = |p: &dynsoar::optim::CycleProblem| {
        search_cycle(p, &[], &set)
            .ok()
            .and_then(|o| o.best)
            .map(|b| (b.avg_net_power_w, b.tf_s))
    };
    let ds = best_of(&problem);
    let no_ds = best_of(&problem.without_wind());
    let mut model = dynsoar::physics::dynamics::FlightModel::new(planner_ac.aircraft(), wind);
    model.rho_kg_m3 = problem.model.rho_kg_m3;
    let loiter = Loiter {
        v_mps: ap.cruise_speed_mps,
        h_m: ap.loiter_height_m,
        radius_m: ap.loiter_radius_m.abs(),
        turn_sign: ap.loiter_radius_m.signum(),
    };
    let loiter_w = loiter_power(
        &model,
        sun.dir_wind_frame(wind.from_rad),
        planner::i1_w(&af, &sun, 1.0),
        &loiter,
        360,
    )
    .map(|l| l.avg_net_power_w);
    Ok(ScenarioBest {
        ds_w: ds.map(|d| d.0),
        ds_tf_s: ds.map(|d| d.1),
        no_ds_w: no_ds.map(|d| d.0),
        loiter_w,
        search_s: t0.elapsed().as_secs_f64(),
    })
}

impl ScenarioReport {
    /// Measured gain over the loiter, J/min (positive: DS used less).
    pub fn gain_j_per_min(&self) -> Option<f64> {
        Some(self.loiter_j_per_min? - self.ds_j_per_min?)
    }

    /// Measured over planned energy per cycle.
    pub fn cycle_ratio(&self) -> Option<f64> {
        let p = self.e_cycle_planned_j?;
        if p.abs() < 1e-9 {
            return None;
        }
        Some(self.e_cycle_measured_j? / p)
    }
}

/// One line on a scenario's conditions.
pub fn conditions(sc: &ScenarioFile) -> String {
    let w = sc.wind_field();
    let prof = match w.profile {
        WindProfile::PowerLaw {
            v_ref_mps,
            h_ref_m,
            exponent,
        } => format!("power V_R {v_ref_mps:.0} m/s H_R {h_ref_m:.0} m p {exponent:.2}"),
        WindProfile::Log {
            v_ref_mps,
            h_ref_m,
            roughness_m,
        } => format!("log V_R {v_ref_mps:.0} m/s H_R {h_ref_m:.0} m z0 {roughness_m:.2} m"),
        WindProfile::Calm => "calm".to_string(),
    };
    let gust = sc
        .wind
        .gusts
        .as_ref()
        .map(|g| format!(", gusts {:.1} m/s", g.sigma_mps))
        .unwrap_or_default();
    let time = sc.time.start_utc.get(..16).unwrap_or(&sc.time.start_utc);
    format!(
        "{:.1} deg, {}Z, {prof}, from {:.0} deg{gust}",
        sc.home.lat_deg, time, sc.wind.from_deg
    )
}

fn record_flight(
    sitl: &mut Sitl,
    duration_s: f64,
    speedup: f64,
    mut stop: impl FnMut() -> bool,
) -> Record {
    let dt = sitl.plant.dt_s;
    let n = (duration_s / dt).round() as u64;
    let ac = sitl.plant.model.aircraft;
    let eta = (ac.solar.eta_m * ac.solar.eta_t).max(1e-6);
    let mut snaps = vec![snap(sitl)];
    let mut marks = Vec::new();
    let mut seen = 0usize;
    let mut next_snap = SNAPSHOT_S;
    let mut pacer = Pacer::new(speedup);
    for _ in 0..n {
        sitl.step();
        if sitl.plant.t_s + 1e-9 >= next_snap {
            next_snap += SNAPSHOT_S;
            snaps.push(snap(sitl));
        }
        for o in &sitl.observed[seen..] {
            if o.name == "DS_CYCLE" {
                marks.push(snap(sitl));
            }
        }
        seen = sitl.observed.len();
        if sitl.plant.ground.is_some() || stop() {
            break;
        }
        pacer.pace(sitl.plant.t_s);
    }
    snaps.push(snap(sitl));
    Record {
        snaps,
        cycle_marks: marks,
        observed: std::mem::take(&mut sitl.observed),
        min_h_m: sitl.min_h_m,
        ground: sitl.plant.ground.is_some(),
        eta,
        end_t_s: sitl.plant.t_s,
    }
}

/// Engaged spans `[start, end)` from the observed `DS_STATE` values.
fn engaged_spans(obs: &[crate::vehicle::Observed], end_t_s: f64) -> Vec<(f64, f64)> {
    let mut spans = Vec::new();
    let mut since: Option<f64> = None;
    for o in obs.iter().filter(|o| o.name == "DS_STATE") {
        let on = (o.value - DS_ENGAGED).abs() < 0.5;
        match (on, since) {
            (true, None) => since = Some(o.t_s),
            (false, Some(t0)) => {
                spans.push((t0, o.t_s));
                since = None;
            }
            _ => {}
        }
    }
    if let Some(t0) = since {
        spans.push((t0, end_t_s));
    }
    spans
}

fn last_value(obs: &[crate::vehicle::Observed], name: &str, until_s: f64) -> Option<f64> {
    obs.iter()
        .rfind(|o| o.name == name && o.t_s <= until_s + 1e-9)
        .map(|o| o.value)
        .filter(|v| v.is_finite())
}

/// Fly `path` for `o.duration_s` in LOITER with no companion, as fast as possible.
fn fly_loiter(path: &Path, o: &FlightOptions) -> Result<Record> {
    let mut s = build(
        path,
        &BuildOptions {
            mode: Some("LOITER".into()),
            wind_message: o.wind_message,
            ..BuildOptions::default()
        },
    )?;
    s.sitl.ap.cfg.guided_after_s = None;
    Ok(record_flight(&mut s.sitl, o.duration_s, 0.0, || false))
}

/// Fly `path` with the companion (engaged, from GUIDED at the start) and, for the
/// baseline, without it; compare.
pub fn fly_scenario(path: &Path, o: &FlightOptions) -> Result<ScenarioReport> {
    use dynsoar::runtime::companion;
    let mut setup = build(
        path,
        &BuildOptions {
            endpoints: vec!["udpin:127.0.0.1:0".to_string()],
            mode: Some("GUIDED".into()),
            wind_message: o.wind_message,
            ..BuildOptions::default()
        },
    )?;
    let sc = setup.sc.clone();
    let resolved = crate::resolve_scenario(path);
    let aircraft = sc.load_aircraft(&resolved).map_err(|e| anyhow!("{e}"))?;
    let config = dynsoar::config::companion::load_or_default(o.companion_config.as_deref())
        .map_err(|e| anyhow!("{e}"))?;
    let port = setup
        .sitl
        .endpoints
        .first()
        .and_then(|e| e.local_addr())
        .ok_or_else(|| anyhow!("the SITL endpoint has no local address"))?
        .port();
    if let Some(d) = &o.tlog_dir {
        std::fs::create_dir_all(d)?;
    }
    let opts = companion::Options {
        connect: format!("udpout:127.0.0.1:{port}"),
        aircraft,
        config,
        tlog_dir: o.tlog_dir.clone(),
        engage: true,
        signing: None,
        max_wall_s: Some(o.duration_s / o.speedup.max(0.1) * 3.0 + 120.0),
        max_flight_s: Some(o.duration_s),
        plan_cache: None,
        status_every_s: None,
    };
    let (cancel_tx, cancel_rx) = tokio::sync::oneshot::channel::<()>();
    let (done_tx, done_rx) = std::sync::mpsc::channel::<()>();
    let companion_thread = std::thread::spawn(move || {
        let rt = match tokio::runtime::Builder::new_multi_thread()
            .worker_threads(2)
            .enable_all()
            .build()
        {
            Ok(rt) => rt,
            Err(e) => return Err(anyhow!("tokio runtime: {e}")),
        };
        let r = rt.block_on(async move {
            tokio::select! {
                r = companion::run(opts, None) => r.map(|_| ()),
                _ = cancel_rx => Ok(()),
            }
        });
        let _ = done_tx.send(());
        r
    });
    setup.sitl.observe = true;
    let wall0 = Instant::now();
    let rec = record_flight(&mut setup.sitl, o.duration_s, o.speedup, || {
        // A companion that stopped early (an error) ends the flight too.
        matches!(
            done_rx.try_recv(),
            Ok(()) | Err(std::sync::mpsc::TryRecvError::Disconnected)
        )
    });
    let wall_s = wall0.elapsed().as_secs_f64();
    let _ = cancel_tx.send(());
    let companion_result = companion_thread
        .join()
        .map_err(|_| anyhow!("the companion thread panicked"))?;
    companion_result?;
    let base = fly_loiter(path, o)?;
    Ok(report(&sc, &rec, &base, wall_s))
}

fn report(sc: &ScenarioFile, rec: &Record, base: &Record, wall_s: f64) -> ScenarioReport {
    let end = rec.end_t_s;
    let spans = engaged_spans(&rec.observed, end);
    let engaged_at = spans.first().map(|s| s.0);
    let engaged_after = engaged_at.map(|t0| {
        let total: f64 = spans.iter().map(|(a, b)| b - a).sum();
        if end - t0 > 1e-9 {
            (total / (end - t0)).clamp(0.0, 1.0)
        } else {
            0.0
        }
    });
    let inside = |t: f64| spans.iter().any(|(a, b)| t >= *a && t <= *b);
    let (mut meas, mut plan, mut n) = (0.0, 0.0, 0usize);
    let mut planned_seen = 0usize;
    for w in rec.cycle_marks.windows(2) {
        let (a, b) = (w[0], w[1]);
        // Both marks inside one engaged span.
        let same_span = spans
            .iter()
            .any(|(s0, s1)| a.t_s >= *s0 && b.t_s <= *s1 + 1e-9);
        if !(inside(a.t_s) && inside(b.t_s) && same_span) {
            continue;
        }
        meas += (b.sun_minus_thrust_j - a.sun_minus_thrust_j) + (b.mech_j - a.mech_j);
        n += 1;
        if let Some(p) = last_value(&rec.observed, "DS_E_CYC", b.t_s) {
            plan += p;
            planned_seen += 1;
        }
    }
    let window_start = engaged_at.unwrap_or(WINDOW_START_S).min(end);
    ScenarioReport {
        name: sc.name.clone(),
        conditions: conditions(sc),
        flight_s: end,
        engaged_at_s: engaged_at,
        engaged_after_frac: engaged_after,
        cycles: n,
        e_cycle_measured_j: (n > 0).then(|| meas / n as f64),
        e_cycle_planned_j: (planned_seen > 0).then(|| plan / planned_seen as f64),
        min_h_m: rec.min_h_m,
        ground_contact: rec.ground,
        window_start_s: window_start,
        ds_j_per_min: rec.battery_j_per_min(window_start),
        loiter_j_per_min: base.battery_j_per_min(window_start),
        planned_gain_w: last_value(&rec.observed, "DS_GAIN", end),
        loiter_min_h_m: base.min_h_m,
        last_state: last_value(&rec.observed, "DS_STATE", end)
            .map(|v| v.round().clamp(0.0, 255.0) as u8),
        last_text: rec
            .observed
            .iter()
            .rev()
            .find(|o| o.name == "STATUSTEXT")
            .map(|o| o.text.clone()),
        wall_s,
        best: None,
    }
}

fn opt(v: Option<f64>, digits: usize) -> String {
    match v {
        Some(x) => format!("{x:.digits$}"),
        None => "-".to_string(),
    }
}

/// The markdown table of a set of reports, with the team's targets checked per row.
pub fn markdown(reports: &[ScenarioReport]) -> String {
    let mut s = String::new();
    let with_best = reports.iter().any(|r| r.best.is_some());
    s.push_str("| scenario | conditions | engaged at (s) | engaged after (%) | cycles | E/cycle measured / planned (J) | ratio | min h (m) | battery DS / loiter (J/min) | gain (J/min) | planned gain (W) | state at end |");
    s.push_str(if with_best {
        " best known DS / no-DS / loiter (W) | gain that exists (W) |\n|---|---|---|---|---|---|---|---|---|---|---|---|---|---|\n"
    } else {
        "\n|---|---|---|---|---|---|---|---|---|---|---|---|\n"
    });
    for r in reports {
        let ground = if r.ground_contact {
            " GROUND CONTACT"
        } else {
            ""
        };
        s.push_str(&format!(
            "| {} | {} | {} | {} | {} | {} / {} | {} | {:.1}{} | {} / {} | {} | {} | {} |\n",
            r.name,
            r.conditions,
            opt(r.engaged_at_s, 0),
            opt(r.engaged_after_frac.map(|f| 100.0 * f), 0),
            r.cycles,
            opt(r.e_cycle_measured_j, 0),
            opt(r.e_cycle_planned_j, 0),
            opt(r.cycle_ratio(), 2),
            r.min_h_m,
            ground,
            opt(r.ds_j_per_min, 0),
            opt(r.loiter_j_per_min, 0),
            opt(r.gain_j_per_min(), 0),
            opt(r.planned_gain_w, 1),
            r.last_state
                .and_then(|k| STATE_NAMES.get(k as usize))
                .unwrap_or(&"-"),
        ));
        if with_best {
            let b = r.best.as_ref();
            s.pop();
            s.push_str(&format!(
                " {} / {} / {} | {} |\n",
                opt(b.and_then(|b| b.ds_w), 1),
                opt(b.and_then(|b| b.no_ds_w), 1),
                opt(b.and_then(|b| b.loiter_w), 1),
                opt(b.and_then(ScenarioBest::gain_w), 1),
            ));
        }
    }
    let n = reports.len();
    let engaged = reports.iter().filter(|r| r.engaged_at_s.is_some()).count();
    let frac_ok = reports
        .iter()
        .filter(|r| r.engaged_after_frac.map(|f| f >= 0.8).unwrap_or(false))
        .count();
    let ratio_ok = reports
        .iter()
        .filter(|r| {
            r.cycle_ratio()
                .map(|x| (x - 1.0).abs() <= 0.15)
                .unwrap_or(false)
        })
        .count();
    let ground = reports.iter().filter(|r| r.ground_contact).count();
    let gain = reports
        .iter()
        .filter(|r| r.gain_j_per_min().map(|g| g > 0.0).unwrap_or(false))
        .count();
    s.push_str(&format!(
        "\n{n} scenarios: {engaged} engaged; {frac_ok} engaged >= 80 % after engaging; {ratio_ok} within 15 % of the planned energy per cycle; {gain} with a measured gain over the loiter; {ground} with ground contact.\n"
    ));
    if with_best {
        let exists: Vec<&ScenarioReport> = reports
            .iter()
            .filter(|r| {
                r.best
                    .as_ref()
                    .and_then(ScenarioBest::gain_w)
                    .is_some_and(|g| g > GAIN_EXISTS_W)
            })
            .collect();
        let got = exists
            .iter()
            .filter(|r| r.gain_j_per_min().is_some_and(|g| g > 0.0))
            .count();
        s.push_str(&format!(
            "{} scenarios where the best-known DS cycle beats the loiter by more than {GAIN_EXISTS_W} W; {got} of them with a measured gain.\n",
            exists.len()
        ));
    }
    s
}

/// A gain over the loiter below this is not counted as one that exists, W (the companion's
/// default `DS_GAINMIN`).
pub const GAIN_EXISTS_W: f64 = 0.5;

/// Every `params/sitl/*.toml` in the repository, sorted by name.
pub fn shipped_scenarios() -> Result<Vec<PathBuf>> {
    let dir = dynsoar::config::repo_params_dir().join("sitl");
    let mut v: Vec<PathBuf> = std::fs::read_dir(&dir)
        .map_err(|e| anyhow!("cannot list {}: {e}", dir.display()))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().map(|x| x == "toml").unwrap_or(false))
        .collect();
    v.sort();
    Ok(v)
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]
    use super::*;
    use crate::vehicle::Observed;

    fn o(t_s: f64, name: &str, value: f64) -> Observed {
        Observed {
            t_s,
            name: name.into(),
            value,
            text: String::new(),
        }
    }

    #[test]
    fn engaged_spans_follow_ds_state() {
        let obs = vec![
            o(1.0, "DS_STATE", 4.0),
            o(2.0, "DS_STATE", 5.0),
            o(3.0, "DS_VR", 5.0),
            o(5.0, "DS_STATE", 3.0),
            o(7.0, "DS_STATE", 5.0),
        ];
        assert_eq!(engaged_spans(&obs, 10.0), vec![(2.0, 5.0), (7.0, 10.0)]);
    }

    #[test]
    fn the_battery_window_counts_stored_energy() {
        let mk = |t_s, battery_j, mech_j| Snap {
            t_s,
            battery_j,
            mech_j,
            sun_minus_thrust_j: 0.0,
        };
        let r = Record {
            snaps: vec![
                mk(0.0, 1000.0, 0.0),
                mk(60.0, 900.0, 0.0),
                mk(120.0, 700.0, 50.0),
            ],
            cycle_marks: vec![],
            observed: vec![],
            min_h_m: 1.0,
            ground: false,
            eta: 0.5,
            end_t_s: 120.0,
        };
        // From 60 s: 200 J drawn, 50 J of mechanical energy stored = 100 J electrical.
        assert!((r.battery_j_per_min(60.0).unwrap() - 100.0).abs() < 1e-9);
    }

    #[test]
    fn the_table_counts_gains_that_exist_against_gains_measured() {
        let rep = |name: &str, measured_gain: f64, best_gain: Option<f64>| ScenarioReport {
            name: name.into(),
            conditions: String::new(),
            flight_s: 420.0,
            engaged_at_s: None,
            engaged_after_frac: None,
            cycles: 0,
            e_cycle_measured_j: None,
            e_cycle_planned_j: None,
            min_h_m: 30.0,
            ground_contact: false,
            window_start_s: 60.0,
            ds_j_per_min: Some(1000.0 - measured_gain),
            loiter_j_per_min: Some(1000.0),
            planned_gain_w: None,
            loiter_min_h_m: 30.0,
            last_state: Some(3),
            last_text: None,
            wall_s: 1.0,
            best: best_gain.map(|g| ScenarioBest {
                ds_w: Some(10.0 + g),
                ds_tf_s: Some(12.0),
                no_ds_w: Some(9.0),
                loiter_w: Some(10.0),
                search_s: 1.0,
            }),
        };
        let plain = markdown(&[rep("a", 5.0, None)]);
        assert!(!plain.contains("gain that exists"));
        let t = markdown(&[
            rep("a", 5.0, Some(3.0)),
            rep("b", 0.0, Some(2.0)),
            rep("c", 0.0, Some(0.2)),
            rep("d", 0.0, None),
        ]);
        // Every row has as many cells as the header.
        let cells = |l: &str| l.matches('|').count();
        let lines: Vec<&str> = t.lines().take(6).collect();
        assert!(lines.iter().all(|l| cells(l) == cells(lines[0])), "{t}");
        assert!(lines[2].contains("13.0 / 9.0 / 10.0 | 3.0 |"), "{t}");
        assert!(lines[5].contains("- / - / - | - |"), "{t}");
        assert!(t.contains("2 scenarios where the best-known DS cycle beats the loiter by more than 0.5 W; 1 of them with a measured gain."), "{t}");
    }
}
