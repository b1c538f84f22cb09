//! The paper's Tables 3-6 in one run: DS vs no DS; `p` = 0.25, 0.6, 1.0; `V_R` = 8, 5, 2 m/s;
//! day 0, 90, 180, 270 (45 deg N). Every case is a day sweep followed by eqs. 16-19; the
//! independent cases run in parallel (rayon).

use crate::mission::budget::Sizing;
use crate::mission::cycle::{CycleSolver, MissionError, Scenario};
use crate::mission::sweep::{day_sweep, DaySite, DaySweep, WarmPolicy};
use rayon::prelude::*;
use serde::Serialize;

/// One row of the paper's tables: `E_charge` (Wh), `m_bat`, `m_T`, `m_sp` (kg).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct PaperRow {
    /// `E_charge`, Wh.
    pub e_charge_wh: f64,
    /// `m_bat`, kg.
    pub m_bat_kg: f64,
    /// `m_T`, kg.
    pub m_t_kg: f64,
    /// `m_sp`, kg.
    pub m_sp_kg: f64,
}

const fn row(e: f64, b: f64, t: f64, s: f64) -> PaperRow {
    PaperRow {
        e_charge_wh: e,
        m_bat_kg: b,
        m_t_kg: t,
        m_sp_kg: s,
    }
}

/// What a case changes from the base scenario.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum Variation {
    /// The base scenario (day 180, `p` = 0.25, `V_R` = 8 m/s).
    Base,
    /// Power-law exponent `p`.
    Exponent {
        /// `p`.
        p: f64,
    },
    /// Reference wind speed `V_R`, m/s.
    WindSpeed {
        /// `V_R`, m/s.
        v_ref_mps: f64,
    },
    /// Day of the year `nd`.
    Day {
        /// `nd`.
        day: f64,
    },
}

/// One case of the study.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Case {
    /// Short label, e.g. `p = 0.6`.
    pub label: &'static str,
    /// The change from the base scenario.
    pub variation: Variation,
    /// The tables it appears in (3-6).
    pub tables: &'static [u8],
    /// The paper's row for the DS variant.
    pub paper_ds: PaperRow,
    /// The paper's row for the no-DS variant (Table 3 only).
    pub paper_no_ds: Option<PaperRow>,
    /// Remark on the paper's row.
    pub paper_note: &'static str,
}

/// The cases of Tables 3-6 (the base case is shared by all four tables).
pub const CASES: [Case; 8] = [
    Case {
        label: "DS (p = 0.25, V_R = 8, nd = 180)",
        variation: Variation::Base,
        tables: &[3, 4, 5, 6],
        paper_ds: row(48.6, 0.355, 0.104, 0.659),
        paper_no_ds: Some(row(1066.36, 7.789, 0.478, 8.467)),
        paper_note: "",
    },
    Case {
        label: "p = 0.6",
        variation: Variation::Exponent { p: 0.6 },
        tables: &[4],
        paper_ds: row(20.1, 0.147, 0.007, 0.354),
        paper_no_ds: None,
        paper_note: "",
    },
    Case {
        label: "p = 1",
        variation: Variation::Exponent { p: 1.0 },
        tables: &[4],
        paper_ds: row(0.0, 0.0, 0.0, 0.0),
        paper_no_ds: None,
        paper_note: "misprint: m_sp = 0 breaks m_sp = 0.2 kg + m_bat + m_T (docs/paper-notes.md)",
    },
    Case {
        label: "V_R = 5",
        variation: Variation::WindSpeed { v_ref_mps: 5.0 },
        tables: &[5],
        paper_ds: row(219.6, 1.605, 0.245, 2.05),
        paper_no_ds: None,
        paper_note: "",
    },
    Case {
        label: "V_R = 2",
        variation: Variation::WindSpeed { v_ref_mps: 2.0 },
        tables: &[5],
        paper_ds: row(327.9, 2.397, 0.306, 2.903),
        paper_no_ds: None,
        paper_note: "",
    },
    Case {
        label: "nd = 0",
        variation: Variation::Day { day: 0.0 },
        tables: &[6],
        paper_ds: row(108.5, 0.793, 0.122, 1.115),
        paper_no_ds: None,
        paper_note: "",
    },
    Case {
        label: "nd = 90",
        variation: Variation::Day { day: 90.0 },
        tables: &[6],
        paper_ds: row(74.3, 0.543, 0.130, 0.873),
        paper_no_ds: None,
        paper_note: "",
    },
    Case {
        label: "nd = 270",
        variation: Variation::Day { day: 270.0 },
        tables: &[6],
        paper_ds: row(77.3, 0.565, 0.113, 0.878),
        paper_no_ds: None,
        paper_note: "",
    },
];

/// Apply a variation to a scenario: the wind profile's `p` or `V_R`, or the site's day.
pub fn apply(base: &Scenario, v: &Variation) -> Scenario {
    let mut s = base.clone();
    match *v {
        Variation::Base => {}
        Variation::Exponent { p } => {
            s.env.wind.exponent = Some(p);
        }
        Variation::WindSpeed { v_ref_mps } => {
            s.env.wind.v_ref_mps = v_ref_mps;
        }
        Variation::Day { day } => {
            s.env.site.day = day;
        }
    }
    s
}

/// The day-sweep site of a scenario.
pub fn site_of(s: &Scenario) -> DaySite {
    DaySite {
        lat_deg: s.env.site.lat_deg,
        day: s.env.site.day,
        attenuation: s.env.site.attenuation,
        wind_from_rad: s.env.wind.from_deg.to_radians(),
    }
}

/// The result of one case.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CaseResult {
    /// The case.
    pub case: Case,
    /// Our sizing with dynamic soaring.
    pub ds: Sizing,
    /// Our sizing without wind (Table 3 only).
    pub no_ds: Option<Sizing>,
    /// The day sweep behind it.
    pub sweep: DaySweep,
    /// Cycles that did not converge in this case's sweep.
    pub unconverged: usize,
    /// Wall time of the case, s.
    pub wall_s: f64,
}

/// Run `cases` on `base`: each a day sweep at `times` (no-DS only where the paper has it),
/// in parallel; `make` builds the solver of a scenario, `tick` is called per cycle.
pub fn run_study<S, F>(
    base: &Scenario,
    cases: &[Case],
    times: &[f64],
    policy: WarmPolicy,
    make: F,
    tick: &(dyn Fn() + Sync),
) -> Result<Vec<CaseResult>, MissionError>
where
    S: CycleSolver,
    F: Fn(&Scenario) -> Result<S, MissionError> + Sync,
{
    cases
        .par_iter()
        .map(|case| {
            let t0 = std::time::Instant::now();
            let sc = apply(base, &case.variation);
            let solver = make(&sc)?;
            let sweep = day_sweep(
                &solver,
                &site_of(&sc),
                times,
                case.paper_no_ds.is_some(),
                policy,
                tick,
            )?;
            let ac = sc.aircraft.aircraft();
            let ps = sc.aircraft.power_system();
            let ds = sweep.sizing(true, ac.solar.eta_m, ac.solar.eta_t, &ps)?;
            let no_ds = if case.paper_no_ds.is_some() {
                Some(sweep.sizing(false, ac.solar.eta_m, ac.solar.eta_t, &ps)?)
            } else {
                None
            };
            Ok(CaseResult {
                case: *case,
                ds,
                no_ds,
                unconverged: sweep.unconverged(),
                sweep,
                wall_s: t0.elapsed().as_secs_f64(),
            })
        })
        .collect()
}
