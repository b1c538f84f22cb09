//! The robustness grid of issue 3: time of day, `V_R` 2-12 m/s, `p` 0.1-1, `h_min` 0.5-5 m,
//! both solar readings (Table 1's 0.16 and the text's 0.64), each solved from the default
//! initial guess (single start, one thread).

use super::{problem_with_sun, solve_cycle, OcpSettings, SqpSettings};
use crate::config::aircraft;
use crate::physics::sun::paper_sun;
use crate::physics::wind::{WindField, WindProfile};

/// `n` conditions `(solar hour, V_R, p, h_min, text solar reading)` spread over the grid.
pub fn grid(n: usize) -> Vec<(f64, f64, f64, f64, bool)> {
    let hours = [6.0, 9.0, 12.0, 15.0, 18.0, 20.0, 0.0];
    let vr = [2.0, 4.0, 6.0, 8.0, 10.0, 12.0];
    let ps = [0.1, 0.25, 0.5, 1.0];
    let hm = [0.5, 1.0, 2.5, 5.0];
    (0..n)
        .map(|i| {
            (
                hours[i % hours.len()],
                vr[(i / 7) % vr.len()],
                ps[(i / 3) % ps.len()],
                hm[(i / 5) % hm.len()],
                (i / 2) % 2 == 1,
            )
        })
        .collect()
}

/// One case at day 180, 45 deg N, `H_R = 20 m`: (converged, description).
pub fn case(
    hour: f64,
    vr: f64,
    pexp: f64,
    hmin: f64,
    i1_553: bool,
    nodes: usize,
) -> (bool, String) {
    let text = if i1_553 {
        aircraft::PAPER_GLIDER_I1_TOML
    } else {
        aircraft::PAPER_GLIDER_TOML
    };
    let Ok(ac) = aircraft::from_str("aircraft", text) else {
        return (false, "aircraft".into());
    };
    let mut ocp = OcpSettings::for_aircraft(&ac.aircraft());
    ocp.nodes = nodes;
    ocp.h_min_m = hmin;
    let wind = WindField::new(WindProfile::PowerLaw {
        v_ref_mps: vr,
        h_ref_m: 20.0,
        exponent: pexp,
    });
    let sun = paper_sun(45.0, 180.0, hour);
    let p = problem_with_sun(&ac, wind, &sun, 1.0, ocp);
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
        Ok(s) => (
            s.converged,
            format!("{d}: {} {:.2} W", s.status.as_str(), s.avg_net_power_w),
        ),
        Err(e) => (false, format!("{d}: error {e}")),
    }
}
