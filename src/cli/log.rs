//! `dynsoar log summary FILE.tlog`: what a flight did, from a tlog (the companion's or the
//! SITL's): time in dynamic soaring, cycles flown, energy per cycle measured against
//! planned, minimum height, events. `dynsoar log plot FILE.tlog -o FILE.png`: the demo's
//! picture of height and battery energy over the flight.

use anyhow::Context;
use dynsoar::runtime::companion::tap::decode_frames;
use dynsoar::runtime::tlog::read_records;
use mavlink::dialects::ardupilotmega::MavMessage as M;

/// Log commands.
#[derive(clap::Subcommand, Debug)]
pub enum Command {
    /// Summarise a tlog.
    Summary {
        /// The tlog file.
        file: std::path::PathBuf,
        /// Print the summary as JSON.
        #[arg(long)]
        json: bool,
    },
    /// Plot height and battery energy over flight time (engaged spans shaded) as a PNG.
    Plot {
        /// The tlog file.
        file: std::path::PathBuf,
        /// Output PNG.
        #[arg(short, long, default_value = "flight.png")]
        out: std::path::PathBuf,
    },
}

/// A flight summary.
#[derive(Debug, Clone, Default, serde::Serialize)]
pub struct FlightSummary {
    /// Records in the file.
    pub records: usize,
    /// Wall time covered by the log, s.
    pub duration_s: f64,
    /// Flight time covered (the autopilot's `time_boot_ms`), s.
    pub flight_s: f64,
    /// Flight time with DS_STATE = engaged, s.
    pub engaged_s: f64,
    /// Cycles flown (largest DS_CYCLE / DS_CYCLES value).
    pub cycles: u64,
    /// Mean planned E_sp per cycle while engaged, J.
    pub planned_e_cycle_j: Option<f64>,
    /// Mean measured net energy per cycle (mechanical equivalent), J.
    pub measured_e_cycle_j: Option<f64>,
    /// Minimum height seen (GLOBAL_POSITION_INT relative altitude), m.
    pub min_height_m: Option<f64>,
    /// Minimum height while engaged, m.
    pub min_height_engaged_m: Option<f64>,
    /// SET_ATTITUDE_TARGET messages.
    pub setpoints: u64,
    /// STATUSTEXT lines with their flight time from the start, s.
    pub events: Vec<(f64, String)>,
    /// Last wind estimate (DS_VR, DS_P).
    pub wind_estimate: Option<(f64, f64)>,
}

fn mean(v: &[f64]) -> Option<f64> {
    (!v.is_empty()).then(|| v.iter().sum::<f64>() / v.len() as f64)
}

/// Summarise the bytes of a tlog.
pub fn summarise(bytes: &[u8]) -> FlightSummary {
    let recs = read_records(bytes);
    let mut s = FlightSummary {
        records: recs.len(),
        ..Default::default()
    };
    let Some(t0) = recs.first().map(|r| r.0) else {
        return s;
    };
    let mut engaged = false;
    let mut last_t = 0.0;
    let mut boot0: Option<f64> = None;
    let mut flight = 0.0f64;
    let mut e_plan = Vec::new();
    let mut e_meas = Vec::new();
    let (mut vr, mut p) = (None, None);
    for (ts, frame) in &recs {
        let t = (ts.saturating_sub(t0)) as f64 * 1e-6;
        last_t = t;
        for (_, _, msg) in decode_frames(frame) {
            let boot_ms = match &msg {
                Some(M::ATTITUDE(a)) => Some(a.time_boot_ms),
                Some(M::GLOBAL_POSITION_INT(g)) => Some(g.time_boot_ms),
                _ => None,
            };
            if let Some(b) = boot_ms {
                let b = b as f64 * 1e-3;
                let b0 = *boot0.get_or_insert(b);
                let f = (b - b0).max(0.0);
                if engaged && f > flight {
                    s.engaged_s += f - flight;
                }
                flight = flight.max(f);
            }
            match msg {
                Some(M::NAMED_VALUE_FLOAT(n)) => {
                    let name = n
                        .name
                        .to_str()
                        .unwrap_or("")
                        .trim_end_matches('\0')
                        .to_string();
                    let v = n.value as f64;
                    match name.as_str() {
                        "DS_STATE" => engaged = v.round() as i64 == 5,
                        "DS_CYCLE" | "DS_CYCLES" => s.cycles = s.cycles.max(v.max(0.0) as u64),
                        "DS_E_CYC" if engaged => e_plan.push(v),
                        "DS_E_MEAS" if engaged => e_meas.push(v),
                        "DS_VR" => vr = Some(v),
                        "DS_P" => p = Some(v),
                        _ => {}
                    }
                }
                Some(M::GLOBAL_POSITION_INT(g)) => {
                    let h = g.relative_alt as f64 * 1e-3;
                    s.min_height_m = Some(s.min_height_m.map_or(h, |m: f64| m.min(h)));
                    if engaged {
                        s.min_height_engaged_m =
                            Some(s.min_height_engaged_m.map_or(h, |m: f64| m.min(h)));
                    }
                }
                Some(M::SET_ATTITUDE_TARGET(_)) => s.setpoints += 1,
                Some(M::STATUSTEXT(st)) => {
                    let text = st
                        .text
                        .to_str()
                        .unwrap_or("?")
                        .trim_end_matches('\0')
                        .to_string();
                    s.events.push((flight, text));
                }
                _ => {}
            }
        }
    }
    s.duration_s = last_t;
    s.flight_s = flight;
    s.planned_e_cycle_j = mean(&e_plan);
    s.measured_e_cycle_j = mean(&e_meas);
    if let (Some(a), Some(b)) = (vr, p) {
        s.wind_estimate = Some((a, b));
    }
    s
}

/// Human-readable text of a summary.
pub fn format(s: &FlightSummary) -> String {
    let mut o = format!(
        "{} records over {:.1} s of flight ({:.1} s wall); dynamic soaring engaged {:.1} s, {} cycles, {} setpoints\n",
        s.records, s.flight_s, s.duration_s, s.engaged_s, s.cycles, s.setpoints
    );
    match (s.planned_e_cycle_j, s.measured_e_cycle_j) {
        (Some(p), Some(m)) => o.push_str(&format!(
            "net energy per cycle: measured {m:.0} J, planned {p:.0} J ({:+.1} %)\n",
            if p.abs() > 1e-9 {
                100.0 * (m - p) / p.abs()
            } else {
                0.0
            }
        )),
        (Some(p), None) => o.push_str(&format!("net energy per cycle: planned {p:.0} J\n")),
        _ => {}
    }
    if let Some(h) = s.min_height_m {
        o.push_str(&format!("minimum height {h:.2} m"));
        if let Some(he) = s.min_height_engaged_m {
            o.push_str(&format!(" (while engaged {he:.2} m)"));
        }
        o.push('\n');
    }
    if let Some((vr, p)) = s.wind_estimate {
        o.push_str(&format!("last wind estimate: V_R {vr:.2} m/s, p {p:.3}\n"));
    }
    if !s.events.is_empty() {
        o.push_str("events:\n");
        for (t, e) in &s.events {
            o.push_str(&format!("  {t:8.2} s  {e}\n"));
        }
    }
    o
}

/// Run.
pub fn run(c: Command) -> anyhow::Result<()> {
    match c {
        Command::Summary { file, json } => {
            let bytes =
                std::fs::read(&file).with_context(|| format!("cannot read {}", file.display()))?;
            let s = summarise(&bytes);
            if json {
                println!("{}", serde_json::to_string_pretty(&s)?);
            } else {
                print!("{}", format(&s));
            }
            Ok(())
        }
        Command::Plot { file, out } => {
            let bytes =
                std::fs::read(&file).with_context(|| format!("cannot read {}", file.display()))?;
            crate::cli::demo::plot_history(&bytes, &out)?;
            println!("plot: {}", out.display());
            Ok(())
        }
    }
}
