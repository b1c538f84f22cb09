//! The optimiser's robustness grid: time of day, `V_R` 2-12 m/s, `p` 0.1-1, `h_min` 0.5-5 m,
//! both solar readings (Table 1's 0.16 and the text's 0.64), each solved from the default
//! initial guess (single start, one thread).

use crate::config::aircraft;
use crate::optim::{problem_with_sun, solve_cycle, OcpSettings, SolveStatus, SqpSettings};
use crate::physics::sun::paper_sun;
use crate::physics::wind::{WindField, WindProfile};

/// `n` distinct conditions `(solar hour, V_R, p, h_min, text solar reading)` of the
/// 7 x 6 x 4 x 4 x 2 = 1344-point grid, visited in the order `j = 905 i mod 1344` (905 is
/// coprime with 1344, so the first 1344 are all distinct; over the first 200 every axis value
/// occurs equally often within one).
pub fn grid(n: usize) -> Vec<(f64, f64, f64, f64, bool)> {
    let hours = [6.0, 9.0, 12.0, 15.0, 18.0, 20.0, 0.0];
    let vr = [2.0, 4.0, 6.0, 8.0, 10.0, 12.0];
    let ps = [0.1, 0.25, 0.5, 1.0];
    let hm = [0.5, 1.0, 2.5, 5.0];
    let total = hours.len() * vr.len() * ps.len() * hm.len() * 2;
    (0..n)
        .map(|i| {
            let mut j = (i * 905) % total;
            let mut digit = |base: usize| {
                let d = j % base;
                j /= base;
                d
            };
            let h = hours[digit(hours.len())];
            let v = vr[digit(vr.len())];
            let p = ps[digit(ps.len())];
            let m = hm[digit(hm.len())];
            let text = digit(2) == 1;
            (h, v, p, m, text)
        })
        .collect()
}

/// The outcome of one grid case.
#[derive(Debug, Clone, PartialEq)]
pub struct Outcome {
    /// The solve converged (from the default start or one of its fallbacks).
    pub converged: bool,
    /// The default start converged by itself, before any fallback.
    pub first_start: bool,
    /// The condition, status and average net power, for reports.
    pub line: String,
    /// Average net power of the returned cycle, W (NaN after an error).
    pub avg_net_power_w: f64,
    /// Solve time of the case (every start it ran), ms.
    pub solve_ms: f64,
    /// SQP iterations over every start it ran.
    pub iterations: usize,
    /// How the default start itself ended (`None` after an error).
    pub first_status: Option<SolveStatus>,
}

/// One case at day 180, 45 deg N, `H_R = 20 m`, with the control-smoothness penalty
/// `smooth_w` (0 = the paper's problem).
pub fn case(
    hour: f64,
    vr: f64,
    pexp: f64,
    hmin: f64,
    i1_553: bool,
    nodes: usize,
    smooth_w: f64,
) -> Outcome {
    let text = if i1_553 {
        aircraft::PAPER_GLIDER_I1_TOML
    } else {
        aircraft::PAPER_GLIDER_TOML
    };
    let Ok(ac) = aircraft::from_str("aircraft", text) else {
        return Outcome {
            converged: false,
            first_start: false,
            line: "aircraft".into(),
            avg_net_power_w: f64::NAN,
            solve_ms: 0.0,
            iterations: 0,
            first_status: None,
        };
    };
    let mut ocp = OcpSettings::for_aircraft(&ac.aircraft());
    ocp.nodes = nodes;
    ocp.h_min_m = hmin;
    ocp.control_rate_weight_w = smooth_w;
    let wind = WindField::new(WindProfile::PowerLaw {
        v_ref_mps: vr,
        h_ref_m: 20.0,
        exponent: pexp,
    });
    let sun = paper_sun(45.0, 180.0, hour);
    let p = problem_with_sun(ac.aircraft(), wind, &sun, 1.0, ocp);
    let sqp = SqpSettings {
        multistart: false,
        threads: 1,
        ..SqpSettings::default()
    };
    let d = format!(
        "hour {hour} V_R {vr} p {pexp} h_min {hmin} solar {}",
        if i1_553 { 0.64 } else { 0.16 }
    );
    match solve_cycle(&p, &sqp, None) {
        Ok(s) => Outcome {
            converged: s.converged,
            first_start: s
                .starts
                .first()
                .map(|r| r.status == SolveStatus::Converged)
                .unwrap_or(false),
            line: format!("{d}: {} {:.2} W", s.status.as_str(), s.avg_net_power_w),
            avg_net_power_w: s.avg_net_power_w,
            solve_ms: s.solve_ms,
            iterations: s.total_iterations(),
            first_status: s.starts.first().map(|r| r.status),
        },
        Err(e) => Outcome {
            converged: false,
            first_start: false,
            line: format!("{d}: error {e}"),
            avg_net_power_w: f64::NAN,
            solve_ms: 0.0,
            iterations: 0,
            first_status: None,
        },
    }
}

#[cfg(test)]
mod tests {
    use super::grid;

    #[test]
    fn the_grid_is_distinct_and_covers_every_axis() {
        let g = grid(200);
        let key = |c: &(f64, f64, f64, f64, bool)| format!("{:?}", c);
        let mut keys: Vec<String> = g.iter().map(key).collect();
        keys.sort();
        keys.dedup();
        assert_eq!(keys.len(), 200);
        #[allow(clippy::type_complexity)]
        let count =
            |f: &dyn Fn(&(f64, f64, f64, f64, bool)) -> bool| g.iter().filter(|c| f(c)).count();
        for h in [6.0, 9.0, 12.0, 15.0, 18.0, 20.0, 0.0] {
            assert!(count(&|c| c.0 == h) >= 28, "hour {h}");
        }
        for v in [2.0, 4.0, 6.0, 8.0, 10.0, 12.0] {
            assert!(count(&|c| c.1 == v) >= 33, "V_R {v}");
        }
        for p in [0.1, 0.25, 0.5, 1.0] {
            assert!(count(&|c| c.2 == p) >= 50, "p {p}");
        }
        for m in [0.5, 1.0, 2.5, 5.0] {
            assert!(count(&|c| c.3 == m) >= 50, "h_min {m}");
        }
        assert!(count(&|c| c.4) >= 100 && count(&|c| !c.4) >= 100);
    }
}
