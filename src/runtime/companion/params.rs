//! The companion's MAVLink parameters (parameter protocol on component 191): a fixed table
//! (the set never changes after it has been read), range-checked sets, and persistence of
//! the values to a TOML file across restarts.

use crate::config::companion::CompanionFile;
use std::collections::BTreeMap;
use std::path::PathBuf;

/// One parameter's definition.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ParamDef {
    /// MAVLink id (<= 16 chars).
    pub name: &'static str,
    /// Smallest allowed value.
    pub min: f64,
    /// Largest allowed value.
    pub max: f64,
    /// Integer-valued (sent as `MAV_PARAM_TYPE_INT32`-like but float encoded as REAL32).
    pub integer: bool,
    /// What it does.
    pub doc: &'static str,
}

/// The companion's parameters, in index order (the MAVLink `param_index`). Code names a
/// parameter by this enum, never by its string, so a misspelt name does not compile.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Param {
    /// `DS_ENABLE`.
    Enable = 0,
    /// `DS_HMIN`.
    HMin,
    /// `DS_HMARGIN`.
    HMargin,
    /// `DS_WMIN`.
    WMin,
    /// `DS_GAINMIN`.
    GainMin,
    /// `DS_OBJ`.
    Obj,
    /// `DS_RP_CYC`.
    RpCyc,
    /// `DS_RP_VR`.
    RpVr,
    /// `DS_RP_P`.
    RpP,
    /// `DS_RP_SUN`.
    RpSun,
    /// `DS_RP_SOC`.
    RpSoc,
    /// `DS_KH`.
    Kh,
    /// `DS_KE`.
    Ke,
}

/// Number of parameters.
pub const COUNT: usize = 13;

impl Param {
    /// Every parameter, in index order.
    pub const ALL: [Param; COUNT] = [
        Param::Enable,
        Param::HMin,
        Param::HMargin,
        Param::WMin,
        Param::GainMin,
        Param::Obj,
        Param::RpCyc,
        Param::RpVr,
        Param::RpP,
        Param::RpSun,
        Param::RpSoc,
        Param::Kh,
        Param::Ke,
    ];

    /// Its definition.
    pub fn def(self) -> &'static ParamDef {
        &DEFS[self as usize]
    }

    /// Its MAVLink id.
    pub fn name(self) -> &'static str {
        self.def().name
    }

    /// The parameter with this MAVLink id.
    pub fn from_name(name: &str) -> Option<Param> {
        Param::ALL.into_iter().find(|p| p.name() == name)
    }

    /// The parameter at this index.
    pub fn from_index(i: usize) -> Option<Param> {
        Param::ALL.get(i).copied()
    }

    /// Is `value` acceptable (finite, in range; integers rounded)? Returns the stored value.
    pub fn check(self, value: f64) -> Result<f64, ParamError> {
        let d = self.def();
        let v = if d.integer { value.round() } else { value };
        if v.is_finite() && v >= d.min && v <= d.max {
            Ok(v)
        } else {
            Err(ParamError::Range {
                name: d.name.to_string(),
                value,
                min: d.min,
                max: d.max,
            })
        }
    }
}

/// The table, in index order ([`Param`] indexes it).
pub const DEFS: [ParamDef; COUNT] = [
    ParamDef {
        name: "DS_ENABLE",
        min: 0.0,
        max: 1.0,
        integer: true,
        doc: "1 allows dynamic soaring when in GUIDED",
    },
    ParamDef {
        name: "DS_HMIN",
        min: 0.2,
        max: 100.0,
        integer: false,
        doc: "height floor h_min, m",
    },
    ParamDef {
        name: "DS_HMARGIN",
        min: 0.0,
        max: 50.0,
        integer: false,
        doc: "steering stops below h_min + this, m",
    },
    ParamDef {
        name: "DS_WMIN",
        min: 0.0,
        max: 40.0,
        integer: false,
        doc: "smallest V_R for DS, m/s",
    },
    ParamDef {
        name: "DS_GAINMIN",
        min: -1000.0,
        max: 1000.0,
        integer: false,
        doc: "smallest DS gain over the no-wind plan, W",
    },
    ParamDef {
        name: "DS_OBJ",
        min: 0.0,
        max: 1.0,
        integer: true,
        doc: "objective: 0 average power, 1 cycle energy",
    },
    ParamDef {
        name: "DS_RP_CYC",
        min: 1.0,
        max: 1000.0,
        integer: false,
        doc: "re-plan at least every N cycles",
    },
    ParamDef {
        name: "DS_RP_VR",
        min: 0.01,
        max: 20.0,
        integer: false,
        doc: "re-plan when V_R moved by this, m/s",
    },
    ParamDef {
        name: "DS_RP_P",
        min: 0.001,
        max: 1.0,
        integer: false,
        doc: "re-plan when p moved by this",
    },
    ParamDef {
        name: "DS_RP_SUN",
        min: 0.001,
        max: 10.0,
        integer: false,
        doc: "re-plan when I_1 moved by this fraction",
    },
    ParamDef {
        name: "DS_RP_SOC",
        min: 0.001,
        max: 1.0,
        integer: false,
        doc: "re-plan when state of charge moved by this",
    },
    ParamDef {
        name: "DS_KH",
        min: 0.0,
        max: 10.0,
        integer: false,
        doc: "vertical acceleration per m of height error, 1/s^2",
    },
    ParamDef {
        name: "DS_KE",
        min: 0.0,
        max: 10.0,
        integer: false,
        doc: "thrust per specific-energy error, 1/s",
    },
];

/// Why a set was refused.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ParamError {
    /// No such parameter.
    #[error("unknown parameter `{0}`")]
    Unknown(String),
    /// Out of range or not finite.
    #[error("{name} = {value} out of range {min} ..= {max}")]
    Range {
        /// Name.
        name: String,
        /// Value.
        value: f64,
        /// Min.
        min: f64,
        /// Max.
        max: f64,
    },
}

/// Current values, with persistence.
#[derive(Debug, Clone)]
pub struct Params {
    values: [f64; COUNT],
    file: Option<PathBuf>,
}

impl Params {
    /// Defaults from the settings file, then the persisted values (if the file exists;
    /// unknown or out-of-range entries in it are ignored with a warning).
    pub fn new(cfg: &CompanionFile, engage: bool) -> (Params, Vec<String>) {
        let e = &cfg.envelope;
        let p = &cfg.planner;
        let t = &cfg.tracker;
        let values = [
            if engage { 1.0 } else { 0.0 },
            e.h_min_m,
            e.h_margin_m,
            e.wind_min_mps,
            e.min_gain_w,
            f64::from(p.objective.code()),
            p.replan_cycles,
            p.replan_v_ref_mps,
            p.replan_exponent,
            p.replan_sun_frac,
            p.replan_soc,
            t.k_height_per_s2,
            t.k_energy_per_s,
        ];
        let mut me = Params {
            values,
            file: cfg.params.file.clone(),
        };
        let mut warnings = Vec::new();
        if let Some(f) = me.file.clone() {
            match std::fs::read_to_string(&f) {
                Ok(text) => match toml::from_str::<BTreeMap<String, f64>>(&text) {
                    Ok(map) => {
                        for (k, v) in map {
                            if engage && k == "DS_ENABLE" {
                                continue;
                            }
                            let r = Param::from_name(&k)
                                .ok_or_else(|| ParamError::Unknown(k.clone()))
                                .and_then(|p| me.set_value(p, v));
                            if let Err(err) = r {
                                warnings.push(format!("{}: {err}; ignored", f.display()));
                            }
                        }
                    }
                    Err(err) => warnings.push(format!("{}: {err}; ignored", f.display())),
                },
                Err(err) if err.kind() == std::io::ErrorKind::NotFound => {}
                Err(err) => warnings.push(format!("{}: {err}", f.display())),
            }
        }
        (me, warnings)
    }

    /// Number of parameters.
    pub fn count(&self) -> usize {
        COUNT
    }

    /// Definition and value by index.
    pub fn by_index(&self, i: usize) -> Option<(&'static ParamDef, f64)> {
        let p = Param::from_index(i)?;
        Some((p.def(), self.get(p)))
    }

    /// Current value.
    pub fn get(&self, p: Param) -> f64 {
        self.values[p as usize]
    }

    /// `DS_ENABLE` is set.
    pub fn enabled(&self) -> bool {
        self.get(Param::Enable) >= 0.5
    }

    /// The steering floor `DS_HMIN + DS_HMARGIN`, m.
    pub fn floor_m(&self) -> f64 {
        self.get(Param::HMin) + self.get(Param::HMargin)
    }

    fn set_value(&mut self, p: Param, value: f64) -> Result<(), ParamError> {
        self.values[p as usize] = p.check(value)?;
        Ok(())
    }

    /// Set `p` (range-checked; NaN and out-of-range values are refused and change nothing)
    /// and persist.
    pub fn set(&mut self, p: Param, value: f64) -> Result<(), ParamError> {
        self.set_value(p, value)?;
        if let Err(e) = self.save() {
            tracing::warn!("cannot persist companion parameters: {e}");
        }
        Ok(())
    }

    /// Set by MAVLink id.
    pub fn set_by_name(&mut self, name: &str, value: f64) -> Result<Param, ParamError> {
        let p = Param::from_name(name).ok_or_else(|| ParamError::Unknown(name.to_string()))?;
        self.set(p, value)?;
        Ok(p)
    }

    /// Write all values to the parameter file (atomic rename).
    pub fn save(&self) -> std::io::Result<()> {
        let Some(f) = &self.file else { return Ok(()) };
        let mut text =
            String::from("# dynsoar companion parameters (written on every PARAM_SET)\n");
        for (d, v) in DEFS.iter().zip(&self.values) {
            text.push_str(&format!("{} = {:?}\n", d.name, v));
        }
        if let Some(dir) = f.parent() {
            if !dir.as_os_str().is_empty() {
                std::fs::create_dir_all(dir)?;
            }
        }
        let tmp = f.with_extension("tmp");
        std::fs::write(&tmp, text)?;
        std::fs::rename(tmp, f)
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    #[test]
    fn names_fit_mavlink_and_sets_persist() {
        for (i, d) in DEFS.iter().enumerate() {
            assert!(d.name.len() <= 16);
            assert_eq!(Param::from_name(d.name).map(|p| p as usize), Some(i));
        }
        let dir = std::env::temp_dir().join(format!("dynsoar-params-{}", std::process::id()));
        let mut cfg = crate::config::companion::load_or_default(None).unwrap();
        cfg.params.file = Some(dir.join("p.toml"));
        let (mut p, w) = Params::new(&cfg, false);
        assert!(w.is_empty());
        assert_eq!(p.get(Param::Enable), 0.0);
        p.set(Param::HMin, 2.5).unwrap();
        p.set_by_name("DS_ENABLE", 1.0).unwrap();
        assert!(p.set(Param::HMin, f64::NAN).is_err());
        assert!(p.set(Param::HMin, 1e9).is_err());
        assert!(p.set_by_name("NOPE", 1.0).is_err());
        assert_eq!(p.get(Param::HMin), 2.5, "a refused set changes nothing");
        let (q, _) = Params::new(&cfg, false);
        assert_eq!(q.get(Param::HMin), 2.5);
        assert_eq!(q.get(Param::Enable), 1.0);
        let _ = std::fs::remove_dir_all(dir);
    }
}
