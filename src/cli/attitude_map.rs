//! `dynsoar attitude-map`: eq. 28 maps (wind eq. 20, solar eq. 25 with the best bank, total)
//! over heading and flight-path angle, their maxima, and the sweeps of Figs. 9, 10 and 12.

use crate::cli::sun::parse_hours;
use anyhow::{bail, Context};
use dynsoar::mission::attitude::{
    self, eq21_max_wind_w, AttitudeInputs, AttitudeMap, Domain, MapKind, SweepPoint,
};
use dynsoar::mission::flags::OptimFlags;
use dynsoar::mission::plot::{self, Series};
use dynsoar::physics::sun::paper_sun;
use std::io::Write;
use std::path::{Path, PathBuf};

/// What to sweep (the maximum of the total map in the upwind-climb half).
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum SweepKind {
    /// Airspeed V, m/s (Fig. 9).
    Speed,
    /// Wind gradient dV_W/dh, 1/s (Fig. 10).
    Shear,
    /// Solar time, h (Figs. 11-12).
    Time,
}

/// Arguments of `dynsoar attitude-map`.
#[derive(clap::Args, Debug)]
#[command(after_help = "Examples:\n  \
    dynsoar attitude-map --speed 21 --shear 0.2 --day 180 --time 12:00 \
    --aircraft params/aircraft/paper_glider_i1_553.toml          # Figs. 6-8 (I_1 = 553.8 W)\n  \
    dynsoar attitude-map --sweep speed --values 10,15,21,25,30   # Fig. 9\n  \
    dynsoar attitude-map --sweep shear --values 0.05,0.1,0.2,0.3 # Fig. 10\n  \
    dynsoar attitude-map --sweep time --values 6,9,12,15,18      # Figs. 11-12\n\n\
    Frame: wind-aligned paper frame (x downwind, y left of downwind, h up); psi from +y toward +x,\n\
    so psi = -90 deg is upwind. The sun is the paper's eqs. 2-3 model at the environment file's\n\
    latitude; I_1 (eq. 22) comes from the aircraft file's solar chain unless --i1-w is given.")]
pub struct Args {
    /// Airspeed V, m/s.
    #[arg(long, default_value_t = 21.0)]
    pub speed: f64,
    /// Wind gradient dV_W/dh, 1/s.
    #[arg(long, default_value_t = 0.2)]
    pub shear: f64,
    /// Day of the year nd (default: the environment file's day).
    #[arg(long)]
    pub day: Option<f64>,
    /// Local solar time, HH:MM or decimal hours.
    #[arg(long, default_value = "12:00")]
    pub time: String,
    /// Override eq. 22's I_1, W (with the sun direction still from day and time).
    #[arg(long)]
    pub i1_w: Option<f64>,
    /// Grid step, deg.
    #[arg(long, default_value_t = 1.0)]
    pub step_deg: f64,
    /// Sweep the maximum over a list of values instead of drawing one set of maps.
    #[arg(long, value_enum)]
    pub sweep: Option<SweepKind>,
    /// Values of the sweep, comma-separated.
    #[arg(long, value_delimiter = ',', allow_negative_numbers = true)]
    pub values: Vec<f64>,
    /// Output directory for CSV and PNG files.
    #[arg(long, default_value = "out/attitude-map")]
    pub out: PathBuf,
    /// Optimiser and parameter-file flags (only --aircraft, --env and --json matter here).
    #[command(flatten)]
    pub flags: OptimFlags,
}

struct Setup {
    mass_kg: f64,
    lat_deg: f64,
    day: f64,
    attenuation: f64,
    wind_from_rad: f64,
    wing_area_m2: f64,
    solar: dynsoar::physics::solar::SolarChain,
    i1_override: Option<f64>,
}

impl Setup {
    fn inputs(&self, v_mps: f64, shear: f64, t_h: f64) -> AttitudeInputs {
        let sun = paper_sun(self.lat_deg, self.day, t_h).attenuated(self.attenuation);
        let up = sun.dir_enu[2] > 0.0;
        let i1 = match self.i1_override {
            Some(i) => i,
            None => self.solar.i1_w(sun.irradiance_w_m2, self.wing_area_m2),
        };
        AttitudeInputs {
            mass_kg: self.mass_kg,
            v_mps,
            shear_per_s: shear,
            sun_dir: sun.dir_wind_frame(self.wind_from_rad),
            i1_w: if up { i1 } else { 0.0 },
        }
    }
}

fn write_map_csv(path: &Path, m: &AttitudeMap) -> anyhow::Result<()> {
    let mut f = std::io::BufWriter::new(
        std::fs::File::create(path).with_context(|| format!("cannot create {}", path.display()))?,
    );
    writeln!(f, "psi_deg,gamma_deg,{}_w", m.kind.name())?;
    for (i, g) in m.gamma_deg.iter().enumerate() {
        for (j, p) in m.psi_deg.iter().enumerate() {
            writeln!(f, "{p},{g},{:.6}", m.values_w[i][j])?;
        }
    }
    Ok(())
}

fn check(a: &Args) -> anyhow::Result<()> {
    if !(a.speed.is_finite() && a.speed > 0.0 && a.speed <= 100.0) {
        bail!("--speed {} is outside (0, 100] m/s", a.speed);
    }
    if !(a.shear.is_finite() && a.shear.abs() <= 10.0) {
        bail!("--shear {} is outside -10..10 1/s", a.shear);
    }
    if !(a.step_deg.is_finite() && a.step_deg >= 0.05 && a.step_deg <= 30.0) {
        bail!("--step-deg {} is outside 0.05..30", a.step_deg);
    }
    if let Some(i) = a.i1_w {
        if !(i.is_finite() && (0.0..=1e5).contains(&i)) {
            bail!("--i1-w {i} is outside 0..100000 W");
        }
    }
    if a.values.iter().any(|v| !v.is_finite()) {
        bail!("--values must be finite numbers");
    }
    Ok(())
}

/// Run `dynsoar attitude-map`.
pub fn run(a: Args) -> anyhow::Result<()> {
    check(&a)?;
    let sc = a.flags.scenario()?;
    let t_h = parse_hours(&a.time)?;
    let day = a.day.unwrap_or(sc.env.site.day);
    if !(0.0..=366.0).contains(&day) {
        bail!("--day {day} is outside 0..366");
    }
    let setup = Setup {
        mass_kg: sc.aircraft.mass_kg,
        lat_deg: sc.env.site.lat_deg,
        day,
        attenuation: sc.env.site.attenuation,
        wind_from_rad: sc.env.wind.from_deg.to_radians(),
        wing_area_m2: sc.aircraft.wing_area_m2,
        solar: sc.aircraft.solar,
        i1_override: a.i1_w,
    };
    std::fs::create_dir_all(&a.out)
        .with_context(|| format!("cannot create {}", a.out.display()))?;
    match a.sweep {
        None => single(&a, &setup, t_h, day),
        Some(kind) => sweep(&a, &setup, kind, t_h, day),
    }
}

fn single(a: &Args, setup: &Setup, t_h: f64, day: f64) -> anyhow::Result<()> {
    let inp = setup.inputs(a.speed, a.shear, t_h);
    let full = Domain::full(a.step_deg);
    let mut out = serde_json::Map::new();
    out.insert("inputs".into(), serde_json::to_value(inp)?);
    out.insert("day".into(), day.into());
    out.insert("solar_time_h".into(), t_h.into());
    let mut files = Vec::new();
    for kind in MapKind::ALL {
        let m = attitude::map(&inp, kind, &full);
        let best = attitude::maximum(&inp, kind, &full);
        let csv = a.out.join(format!("{}.csv", kind.name()));
        let png = a.out.join(format!("{}.png", kind.name()));
        write_map_csv(&csv, &m)?;
        let title = format!(
            "{} power (eq. {}), V = {} m/s, dVw/dh = {} 1/s, nd = {day}, {t_h:.2} h, I1 = {:.1} W",
            kind.name(),
            match kind {
                MapKind::Wind => "20",
                MapKind::Solar => "25",
                MapKind::Total => "28",
            },
            a.speed,
            a.shear,
            inp.i1_w
        );
        files.push(csv.display().to_string());
        if plot::figure(plot::heatmap(&png, &title, &m))? {
            files.push(png.display().to_string());
        }
        let mut o = serde_json::to_value(best)?;
        if let Some(obj) = o.as_object_mut() {
            match kind {
                MapKind::Wind => {
                    obj.insert("eq21_w".into(), eq21_max_wind_w(&inp).into());
                }
                MapKind::Solar => {
                    obj.insert("eq27_w".into(), inp.i1_w.into());
                }
                MapKind::Total => {
                    let half =
                        attitude::maximum(&inp, MapKind::Total, &Domain::upwind_climb(a.step_deg));
                    obj.insert("upwind_climb_half".into(), serde_json::to_value(half)?);
                }
            }
        }
        out.insert(kind.name().into(), o);
    }
    out.insert("files".into(), serde_json::json!(files));
    if a.flags.json {
        println!("{}", serde_json::Value::Object(out));
    } else {
        println!(
            "attitude maps at V = {} m/s, dV_W/dh = {} 1/s, m = {} kg, nd = {day}, solar time {t_h:.2} h",
            a.speed, a.shear, inp.mass_kg
        );
        println!(
            "  sun (wind frame) = [{:.4}, {:.4}, {:.4}], I_1 = {:.1} W",
            inp.sun_dir[0], inp.sun_dir[1], inp.sun_dir[2], inp.i1_w
        );
        for kind in MapKind::ALL {
            let m = attitude::maximum(&inp, kind, &full);
            let extra = match kind {
                MapKind::Wind => format!("  (eq. 21: {:.2} W)", eq21_max_wind_w(&inp)),
                MapKind::Solar => format!("  (eq. 27: I_1 = {:.2} W)", inp.i1_w),
                MapKind::Total => String::new(),
            };
            println!(
                "  {:<6} max {:9.2} W at psi = {:7.2} deg, gamma = {:6.2} deg{extra}",
                kind.name(),
                m.value_w,
                m.psi_deg,
                m.gamma_deg
            );
        }
        println!("  wrote {}", files.join(", "));
    }
    Ok(())
}

fn sweep(a: &Args, setup: &Setup, kind: SweepKind, t_h: f64, day: f64) -> anyhow::Result<()> {
    let values = if a.values.is_empty() {
        match kind {
            SweepKind::Speed => vec![10.0, 13.0, 16.0, 19.0, 21.0, 25.0, 30.0],
            SweepKind::Shear => vec![0.05, 0.1, 0.15, 0.2, 0.3, 0.4],
            SweepKind::Time => vec![6.0, 9.0, 12.0, 15.0, 18.0],
        }
    } else {
        a.values.clone()
    };
    let pts: Vec<(f64, AttitudeInputs)> = values
        .iter()
        .map(|&v| {
            let inp = match kind {
                SweepKind::Speed => setup.inputs(v, a.shear, t_h),
                SweepKind::Shear => setup.inputs(a.speed, v, t_h),
                SweepKind::Time => setup.inputs(a.speed, a.shear, v),
            };
            (v, inp)
        })
        .collect();
    let half = Domain::upwind_climb(a.step_deg);
    let res: Vec<SweepPoint> = attitude::sweep(&pts, &half);
    let name = match kind {
        SweepKind::Speed => "speed",
        SweepKind::Shear => "shear",
        SweepKind::Time => "time",
    };
    let unit = match kind {
        SweepKind::Speed => "V (m/s)",
        SweepKind::Shear => "dV_W/dh (1/s)",
        SweepKind::Time => "solar time (h)",
    };
    let csv = a.out.join(format!("sweep_{name}.csv"));
    {
        let mut f = std::io::BufWriter::new(
            std::fs::File::create(&csv)
                .with_context(|| format!("cannot create {}", csv.display()))?,
        );
        writeln!(f, "{name},p_in_max_w,psi_deg,gamma_deg,wind_max_w,solar_at_max_w,near_max_points,distance_to_wind_optimum_deg")?;
        for r in &res {
            writeln!(
                f,
                "{},{:.4},{:.4},{:.4},{:.4},{:.4},{},{:.4}",
                r.value,
                r.max.value_w,
                r.max.psi_deg,
                r.max.gamma_deg,
                r.wind_max_w,
                r.solar_at_max_w,
                r.near_max_points,
                r.distance_to_wind_optimum_deg
            )?;
        }
    }
    let png = a.out.join(format!("sweep_{name}.png"));
    let drawn = plot::figure(plot::lines(
        &png,
        &format!("maximum of eq. 28 vs {unit} (upwind-climb half), nd = {day}"),
        unit,
        "P_in max (W)",
        &[
            Series::new(
                "P_in max",
                res.iter().map(|r| (r.value, r.max.value_w)).collect(),
            ),
            Series::new(
                "eq. 21 wind max",
                res.iter().map(|r| (r.value, r.wind_max_w)).collect(),
            ),
            Series::new(
                "solar at the max",
                res.iter().map(|r| (r.value, r.solar_at_max_w)).collect(),
            ),
        ],
    ))?;
    let png2 = a.out.join(format!("sweep_{name}_attitude.png"));
    let drawn2 = plot::figure(plot::lines(
        &png2,
        &format!("attitude of the maximum vs {unit}"),
        unit,
        "deg",
        &[
            Series::new(
                "psi at max",
                res.iter().map(|r| (r.value, r.max.psi_deg)).collect(),
            ),
            Series::new(
                "gamma at max",
                res.iter().map(|r| (r.value, r.max.gamma_deg)).collect(),
            ),
            Series::new(
                "distance to (-90, 45)",
                res.iter()
                    .map(|r| (r.value, r.distance_to_wind_optimum_deg))
                    .collect(),
            ),
        ],
    ))?;
    let mut files = vec![csv.display().to_string()];
    if drawn {
        files.push(png.display().to_string());
    }
    if drawn2 {
        files.push(png2.display().to_string());
    }
    if kind == SweepKind::Time {
        // Fig. 11: the total map at each time.
        for (v, inp) in &pts {
            let m = attitude::map(inp, MapKind::Total, &Domain::full(a.step_deg));
            let p = a.out.join(format!("total_{v:05.2}h.png"));
            if plot::figure(plot::heatmap(
                &p,
                &format!(
                    "total power (eq. 28) at {v:.2} h, nd = {day}, I1 = {:.1} W",
                    inp.i1_w
                ),
                &m,
            ))? {
                files.push(p.display().to_string());
            }
        }
    }
    if a.flags.json {
        println!(
            "{}",
            serde_json::json!({ "sweep": name, "day": day, "points": res, "files": files })
        );
    } else {
        println!("maximum of the total power (eq. 28), -180 < psi <= 0, 0 <= gamma <= 90 deg, nd = {day}");
        println!(
            "  {name:>8}  P_in_max_W  psi_deg  gamma_deg  wind_max_W  solar_W  dist_to(-90,45)"
        );
        for r in &res {
            println!(
                "  {:8.3}  {:10.2}  {:7.2}  {:9.2}  {:10.2}  {:7.2}  {:8.2}",
                r.value,
                r.max.value_w,
                r.max.psi_deg,
                r.max.gamma_deg,
                r.wind_max_w,
                r.solar_at_max_w,
                r.distance_to_wind_optimum_deg
            );
        }
        println!("  wrote {}", files.join(", "));
    }
    Ok(())
}
