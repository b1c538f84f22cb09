//! `dynsoar aircraft fit FLIGHT.tlog`: identify an aircraft file from a flight log
//! ([`dynsoar::mission::ident`]): the drag polar, the lift curve and the thrust per throttle,
//! with their standard errors.

use anyhow::{bail, Context};
use dynsoar::config::aircraft::{self, AircraftFile};
use dynsoar::mission::ident::{self, FitSettings, Sample};
use dynsoar::runtime::companion::tap::decode_frames;
use dynsoar::runtime::tlog::read_records;
use mavlink::dialects::ardupilotmega::MavMessage as M;
use std::path::{Path, PathBuf};

/// Aircraft commands.
#[derive(clap::Subcommand, Debug)]
pub enum Command {
    /// Identify the drag polar (C_D0, K_D), lift slope and zero-lift angle, and thrust per
    /// throttle (with its lag) from a flight log (VFR_HUD airspeed and throttle, ATTITUDE,
    /// GLOBAL_POSITION_INT height and velocity) of an ordinary flight with glides or throttle
    /// steps and turns, in still air or a uniform wind (estimated from the wind triangle). Mass
    /// and wing geometry come from --base. Prints the estimates with their standard errors;
    /// refuses a log that does not determine them, naming what is missing.
    #[command(
        after_help = "Example:\n  dynsoar aircraft fit flight.tlog --base params/aircraft/arduplane_sitl_plane.toml --out fitted.toml"
    )]
    Fit {
        /// The tlog (a ground station's, the companion's or a SITL's).
        file: PathBuf,
        /// Aircraft file giving the mass, wing area and span, limits, solar chain and power
        /// system (default: the embedded paper glider); the fitted values replace its own.
        #[arg(long)]
        base: Option<PathBuf>,
        /// Mass, kg (overrides --base).
        #[arg(long)]
        mass_kg: Option<f64>,
        /// Wing area, m^2 (overrides --base).
        #[arg(long)]
        wing_area_m2: Option<f64>,
        /// Air density that turns the logged (equivalent) airspeed into dynamic pressure.
        #[arg(long, default_value_t = dynsoar::physics::constants::RHO_SEA_LEVEL_KG_M3)]
        rho_kg_m3: f64,
        /// Write the identified aircraft file here.
        #[arg(long)]
        out: Option<PathBuf>,
        /// Print the fit as JSON.
        #[arg(long)]
        json: bool,
    },
}

/// The autopilot's samples in a tlog: one per GLOBAL_POSITION_INT of component 1, with the
/// latest ATTITUDE received before it and the VFR_HUD that follows it. VFR_HUD carries no
/// time: an autopilot sends it in the same pass as the position (ArduPlane and dynsoar-sitl
/// send ATTITUDE, GLOBAL_POSITION_INT, VFR_HUD in that order), so it belongs to the position
/// before it; a position with no VFR_HUD before the next one keeps the latest earlier one.
/// Time is the autopilot's `time_boot_ms`.
pub fn samples_from_tlog(bytes: &[u8]) -> anyhow::Result<Vec<Sample>> {
    let mut out = Vec::new();
    let mut hud: Option<(f64, f64)> = None;
    let mut att: Option<(u32, f64, f64, f64)> = None;
    // A position waiting for its VFR_HUD.
    let mut pending: Option<Sample> = None;
    let (mut n_hud, mut n_att, mut n_gpi) = (0usize, 0usize, 0usize);
    let mut last_boot_ms = 0u32;
    let flush = |p: &mut Option<Sample>, hud: Option<(f64, f64)>, out: &mut Vec<Sample>| {
        if let (Some(mut x), Some((v, thr))) = (p.take(), hud) {
            x.airspeed_mps = v;
            x.throttle = thr;
            out.push(x);
        }
    };
    'records: for (_, frame) in read_records(bytes) {
        for (_, compid, msg) in decode_frames(&frame) {
            if compid != 1 {
                continue;
            }
            match msg {
                Some(M::VFR_HUD(v)) => {
                    n_hud += 1;
                    hud = Some((v.airspeed as f64, v.throttle as f64 / 100.0));
                    flush(&mut pending, hud, &mut out);
                }
                Some(M::ATTITUDE(a)) => {
                    n_att += 1;
                    att = Some((a.time_boot_ms, a.roll as f64, a.pitch as f64, a.yaw as f64));
                }
                Some(M::GLOBAL_POSITION_INT(g)) => {
                    n_gpi += 1;
                    if g.time_boot_ms < last_boot_ms {
                        // A reboot: a new clock; keep the flight before it only.
                        break 'records;
                    }
                    last_boot_ms = g.time_boot_ms;
                    flush(&mut pending, hud, &mut out);
                    if let Some((ta, roll, pitch, yaw)) = att {
                        // An attitude older than 0.5 s of flight is stale.
                        if g.time_boot_ms.saturating_sub(ta) <= 500 {
                            pending = Some(Sample {
                                t_s: g.time_boot_ms as f64 * 1e-3,
                                airspeed_mps: f64::NAN,
                                throttle: f64::NAN,
                                h_m: g.relative_alt as f64 * 1e-3,
                                v_ned_mps: [
                                    g.vx as f64 * 1e-2,
                                    g.vy as f64 * 1e-2,
                                    g.vz as f64 * 1e-2,
                                ],
                                roll_rad: roll,
                                pitch_rad: pitch,
                                yaw_rad: yaw,
                            });
                        }
                    }
                }
                _ => {}
            }
        }
    }
    flush(&mut pending, hud, &mut out);
    let mut missing = Vec::new();
    if n_hud == 0 {
        missing.push("airspeed and throttle (no VFR_HUD from the autopilot)");
    }
    if n_att == 0 {
        missing.push("attitude (no ATTITUDE from the autopilot)");
    }
    if n_gpi == 0 {
        missing.push("height and time (no GLOBAL_POSITION_INT from the autopilot)");
    }
    if !missing.is_empty() {
        bail!("the log lacks {}", missing.join(", "));
    }
    Ok(out)
}

/// The base file with the fitted values in place.
pub fn fitted_file(base: &AircraftFile, f: &ident::Fit) -> AircraftFile {
    let mut a = base.clone();
    a.name = format!("{}-fitted", base.name);
    a.cd0 = f.cd0.value;
    a.k_d = f.k_d.value;
    a.thrust_max_n = f.thrust_per_throttle_n.value;
    a.lift_slope_per_rad = f.lift_slope_per_rad.value;
    a.alpha_zero_lift_deg = f.alpha_zero_lift_rad.value.to_degrees();
    a
}

/// Human-readable report of a fit.
pub fn report(f: &ident::Fit) -> String {
    let row = |name: &str, e: ident::Estimate, unit: &str| {
        format!(
            "  {name:<22} {:>10.4} +- {:<8.4} {unit} ({:.1} %)\n",
            e.value,
            e.se,
            100.0 * e.rel_se()
        )
    };
    let mut s = String::new();
    s.push_str(&row("C_D0", f.cd0, ""));
    s.push_str(&row("K_D", f.k_d, ""));
    s.push_str(&row("lift slope", f.lift_slope_per_rad, "1/rad"));
    s.push_str(&row(
        "zero-lift alpha",
        ident::Estimate {
            value: f.alpha_zero_lift_rad.value.to_degrees(),
            se: f.alpha_zero_lift_rad.se.to_degrees(),
        },
        "deg",
    ));
    s.push_str(&row(
        "thrust at full throttle",
        f.thrust_per_throttle_n,
        "N",
    ));
    s.push_str(&format!(
        "  {:<22} {:>10.2} +- {:<8.2} s (first-order, behind the logged throttle)\n",
        "thrust lag", f.thrust_lag_s.value, f.thrust_lag_s.se
    ));
    s.push_str(&format!(
        "  wind {:.2} m/s north, {:.2} m/s east (wind triangle); logged airspeed {:.4} x the \
         kinematic true airspeed\n",
        f.wind_ne_mps.0, f.wind_ne_mps.1, f.airspeed_scale
    ));
    s.push_str(&format!(
        "  from {} samples over {:.0} s of flight: {:.0} s of turns, throttle span {:.0} %, \
         C_L {:.2}..{:.2}, airspeed {:.1}..{:.1} m/s; residuals {:.2} N (energy), {:.3} (C_L)\n",
        f.samples,
        f.duration_s,
        f.turning_s,
        100.0 * f.throttle_span,
        f.cl_range.0,
        f.cl_range.1,
        f.airspeed_range_mps.0,
        f.airspeed_range_mps.1,
        f.force_rms_n,
        f.cl_rms
    ));
    s.push_str("  (standard errors: least squares, inflated for the residuals' autocorrelation)\n");
    s
}

fn write_out(path: &Path, file: &AircraftFile, f: &ident::Fit, log: &Path) -> anyhow::Result<()> {
    let body = toml::to_string(file).context("cannot serialise the aircraft file")?;
    let mut text = format!(
        "# Identified by `dynsoar aircraft fit` from {}.\n",
        log.display()
    );
    for line in report(f).lines() {
        text.push_str(&format!("# {}\n", line.trim_start()));
    }
    text.push_str(
        "# Mass, geometry, C_L max, limits, solar chain and power system are the base file's.\n",
    );
    text.push_str(&body);
    std::fs::write(path, text).with_context(|| format!("cannot write {}", path.display()))?;
    // What was written must load as an aircraft file.
    aircraft::load(path)?;
    Ok(())
}

/// Run.
pub fn run(c: Command) -> anyhow::Result<()> {
    match c {
        Command::Fit {
            file,
            base,
            mass_kg,
            wing_area_m2,
            rho_kg_m3,
            out,
            json,
        } => {
            let base = aircraft::load_or_default(base.as_deref())?;
            let bytes =
                std::fs::read(&file).with_context(|| format!("cannot read {}", file.display()))?;
            let samples = samples_from_tlog(&bytes).with_context(|| file.display().to_string())?;
            let mut st = FitSettings::new(
                mass_kg.unwrap_or(base.mass_kg),
                wing_area_m2.unwrap_or(base.wing_area_m2),
            );
            if !(rho_kg_m3.is_finite() && rho_kg_m3 > 0.0) {
                bail!("--rho-kg-m3 {rho_kg_m3}: must be a positive density");
            }
            st.rho_kg_m3 = rho_kg_m3;
            if !(st.mass_kg > 0.0 && st.wing_area_m2 > 0.0) {
                bail!("mass and wing area must be positive");
            }
            let f = ident::fit(&samples, &st).with_context(|| file.display().to_string())?;
            let mut fitted = fitted_file(&base, &f);
            fitted.mass_kg = st.mass_kg;
            fitted.wing_area_m2 = st.wing_area_m2;
            if json {
                println!("{}", serde_json::to_string_pretty(&f)?);
            } else {
                println!(
                    "aircraft fit of {} (mass {} kg, wing area {} m^2, rho {} kg/m^3):",
                    file.display(),
                    st.mass_kg,
                    st.wing_area_m2,
                    st.rho_kg_m3
                );
                print!("{}", report(&f));
            }
            if let Some(p) = out {
                write_out(&p, &fitted, &f, &file)?;
                if !json {
                    println!("wrote {}", p.display());
                }
            }
            Ok(())
        }
    }
}
