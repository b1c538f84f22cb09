//! `dynsoar sun`: where the sun is and how strong it is.

use anyhow::{bail, Context};
use dynsoar::config::aircraft;
use dynsoar::physics::ephemeris::{parse_utc_iso8601, sun_position};
use dynsoar::physics::sun::{paper_declination_rad, paper_sun, Sun};
use std::path::PathBuf;

/// Which sun model.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum SunModel {
    /// NREL SPA from latitude, longitude and UTC (what the companion uses in flight).
    Spa,
    /// The paper's eqs. 2-3 in local solar time (morning and afternoon told apart:
    /// docs/paper-notes.md).
    Paper,
}

/// Arguments of `dynsoar sun`.
#[derive(clap::Args, Debug)]
#[command(
    after_help = "Examples:\n  dynsoar sun --lat 45 --lon 7.6 --utc 2026-06-29T18:00:00Z --json\n  dynsoar sun --model paper --lat 45 --day 180 --solar-time 18:00 --json\n\nElevation is geometric (no refraction); azimuth is clockwise from true north; extra_wm2 is the\ntop-of-atmosphere normal irradiance (solar constant 1367 W/m^2). i1_w is eq. 22's I_1 for the\naircraft file's solar chain (default: the paper glider, Table 1's eta_sc*eta_asc = 0.16)."
)]
pub struct Args {
    /// Sun model.
    #[arg(long, value_enum, default_value_t = SunModel::Spa)]
    pub model: SunModel,
    /// Latitude, degrees north.
    #[arg(long, allow_negative_numbers = true)]
    pub lat: f64,
    /// Longitude, degrees east (SPA model).
    #[arg(long, allow_negative_numbers = true, default_value_t = 0.0)]
    pub lon: f64,
    /// UTC time, ISO 8601 like 2026-06-29T18:00:00Z (SPA model; default: now).
    #[arg(long)]
    pub utc: Option<String>,
    /// Day of the year from January 1, `nd` of eq. 2 (paper model).
    #[arg(long, default_value_t = 180.0)]
    pub day: f64,
    /// Local solar time, HH:MM or decimal hours (paper model).
    #[arg(long, default_value = "12:00")]
    pub solar_time: String,
    /// Aircraft file for I_1 (default: embedded paper glider).
    #[arg(long)]
    pub aircraft: Option<PathBuf>,
    /// Print one JSON object instead of text.
    #[arg(long)]
    pub json: bool,
}

/// Parse `HH:MM`, `HH:MM:SS` or decimal hours into hours.
pub fn parse_hours(s: &str) -> anyhow::Result<f64> {
    let parts: Vec<&str> = s.trim().split(':').collect();
    let h = match parts.as_slice() {
        [h] => h
            .parse::<f64>()
            .with_context(|| format!("`{s}` is not a time"))?,
        [h, m] => h.parse::<f64>()? + m.parse::<f64>()? / 60.0,
        [h, m, sec] => h.parse::<f64>()? + m.parse::<f64>()? / 60.0 + sec.parse::<f64>()? / 3600.0,
        _ => bail!("`{s}` is not a time of day (HH:MM or decimal hours)"),
    };
    if !(0.0..=24.0).contains(&h) {
        bail!("time of day `{s}` is outside 00:00-24:00");
    }
    Ok(h)
}

/// Run `dynsoar sun`.
pub fn run(a: Args) -> anyhow::Result<()> {
    if !(-90.0..=90.0).contains(&a.lat) {
        bail!("--lat {} is outside -90..90 degrees", a.lat);
    }
    if !a.lon.is_finite() || !(-180.0..=180.0).contains(&a.lon) {
        bail!("--lon {} is outside -180..180 degrees", a.lon);
    }
    let ac = aircraft::load_or_default(a.aircraft.as_deref())?;
    let mut obj = serde_json::Map::new();
    let sun: Sun = match a.model {
        SunModel::Spa => {
            let unix_s = match &a.utc {
                Some(u) => parse_utc_iso8601(u).with_context(|| {
                    format!("--utc `{u}` is not an ISO 8601 UTC time like 2026-06-29T18:00:00Z")
                })?,
                None => dynsoar_now_unix_s(),
            };
            let p =
                sun_position(a.lat, a.lon, unix_s).context("ephemeris failed for these inputs")?;
            obj.insert("model".into(), "spa".into());
            obj.insert("unix_time_s".into(), unix_s.into());
            obj.insert("distance_au".into(), p.distance_au.into());
            Sun::from_ephemeris(&p)
        }
        SunModel::Paper => {
            let t = parse_hours(&a.solar_time)?;
            if !(0.0..=366.0).contains(&a.day) {
                bail!("--day {} is outside 0..366", a.day);
            }
            obj.insert("model".into(), "paper".into());
            obj.insert("day".into(), a.day.into());
            obj.insert("solar_time_h".into(), t.into());
            obj.insert(
                "declination_deg".into(),
                paper_declination_rad(a.day).to_degrees().into(),
            );
            paper_sun(a.lat, a.day, t)
        }
    };
    let el = sun.elevation_rad().to_degrees();
    let az = sun.azimuth_rad().to_degrees();
    let up = el > 0.0;
    let i1 = if up {
        ac.solar.i1_w(sun.irradiance_w_m2, ac.wing_area_m2)
    } else {
        0.0
    };
    obj.insert("elevation_deg".into(), el.into());
    obj.insert("azimuth_deg".into(), az.into());
    obj.insert("extra_wm2".into(), sun.irradiance_w_m2.into());
    obj.insert("dir_enu".into(), serde_json::json!(sun.dir_enu));
    obj.insert("above_horizon".into(), up.into());
    obj.insert("i1_w".into(), i1.into());
    obj.insert("aircraft".into(), ac.name.clone().into());
    obj.insert(
        "eta_sc_eta_asc".into(),
        (ac.solar.eta_sc * ac.solar.eta_asc).into(),
    );
    if a.json {
        println!("{}", serde_json::Value::Object(obj));
    } else {
        println!("sun ({:?} model) at lat {:.4} deg", a.model, a.lat);
        println!("  elevation   {el:9.4} deg (geometric, no refraction)");
        println!("  azimuth     {az:9.4} deg (clockwise from true north)");
        println!(
            "  irradiance  {:9.2} W/m^2 (top of atmosphere)",
            sun.irradiance_w_m2
        );
        println!(
            "  I_1 (eq.22) {i1:9.2} W for {} (eta_sc*eta_asc = {:.2}){}",
            ac.name,
            ac.solar.eta_sc * ac.solar.eta_asc,
            if up { "" } else { ", sun below the horizon" }
        );
    }
    Ok(())
}

fn dynsoar_now_unix_s() -> f64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_secs_f64())
        .unwrap_or(0.0)
}
