//! Symmetries of the cycle problem: maps that carry one condition's cycle onto another
//! condition's cycle of the same average power.
//!
//! In the wind-aligned frame (`x` along the wind, `y` across, `h` up; heading `psi` from
//! `+y` toward `+x`) the wind field `V_w(h)` along `x` (eqs. 1-7) is unchanged by
//! - the **mirror** `y -> -y`: heading `psi -> pi - psi`, bank `mu -> -mu`, the turn sense
//!   reversed; the sun vector's `y` component changes sign. Eqs. 7-9 and the panel normal of
//!   eq. 20 are mirror-symmetric, so the mirrored cycle flies the same energy in the
//!   mirrored sun;
//! - in **calm** air only, any **turn** about the vertical by `delta` (heading
//!   `psi -> psi + delta`, positions turned with it): without a wind axis the sun's azimuth
//!   is free.
//!
//! The transcription fixes `psi_0 = 0` and `x_0 = y_0 = 0` (eq. 35 and the fixes of
//! [`super::transcription`]); a mapped cycle is therefore started again at the node whose
//! heading is closest to a whole turn (a time shift of the same periodic cycle) and moved
//! to the origin. The heading left at that node (at most half an interval's turn) is, in
//! calm air, taken out by turning the whole cycle a little further (the map applied is
//! then that turn, [`Symmetry::cycle`] returns it); in wind it stays in `psi_0` for the
//! solve that follows to remove.

use super::CycleSolution;
use crate::physics::dynamics::State;
use std::f64::consts::{PI, TAU};

/// A map of the wind-aligned frame that keeps the cycle problem's wind field.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Symmetry {
    /// Mirror `y -> -y` first.
    pub mirror: bool,
    /// Then turn about the vertical by this angle (from `+y` toward `+x`), rad; only a
    /// symmetry in calm air.
    pub turn_rad: f64,
}

impl Symmetry {
    /// The identity.
    pub const IDENTITY: Symmetry = Symmetry {
        mirror: false,
        turn_rad: 0.0,
    };

    /// Whether this is the identity.
    pub fn is_identity(&self) -> bool {
        !self.mirror && self.turn_rad == 0.0
    }

    /// A vector `[x, y, z]` of the wind-aligned frame mapped (the sun vector, say).
    pub fn vector(&self, v: [f64; 3]) -> [f64; 3] {
        let [x, y, z] = v;
        let y = if self.mirror { -y } else { y };
        let (s, c) = self.turn_rad.sin_cos();
        [x * c + y * s, y * c - x * s, z]
    }

    /// Short description for the reports (`mirrored`, `turned 35 deg`).
    pub fn describe(&self) -> String {
        let mut parts = Vec::new();
        if self.mirror {
            parts.push("mirrored".to_string());
        }
        if self.turn_rad != 0.0 {
            parts.push(format!("turned {:.0} deg", self.turn_rad.to_degrees()));
        }
        parts.join(", ")
    }

    /// The cycle mapped, started again where its heading is closest to a whole turn, at
    /// the origin, and the map actually applied (in calm air the turn differs from this one
    /// by the heading left at the new start node). The result carries no multipliers (a
    /// different sense or start node would not match them). A cycle without nodes is
    /// returned as it is.
    pub fn cycle(&self, c: &CycleSolution) -> (CycleSolution, Symmetry) {
        let m = c.controls.len();
        if self.is_identity() || m == 0 || c.states.len() != m + 1 {
            return (c.clone(), *self);
        }
        let sense = if self.mirror {
            -c.turn_sign
        } else {
            c.turn_sign
        };
        let (s, co) = self.turn_rad.sin_cos();
        let map_state = |st: &State<f64>| {
            let (psi, y) = if self.mirror {
                (PI - st.psi_rad, -st.y_m)
            } else {
                (st.psi_rad, st.y_m)
            };
            State {
                psi_rad: psi + self.turn_rad,
                x_m: st.x_m * co + y * s,
                y_m: y * co - st.x_m * s,
                ..*st
            }
        };
        let states: Vec<State<f64>> = c.states.iter().map(map_state).collect();
        // The node whose heading is closest to a whole turn.
        let off = |psi: f64| psi - TAU * (psi / TAU).round();
        let k0 = (0..m)
            .min_by(|&a, &b| {
                off(states[a].psi_rad)
                    .abs()
                    .total_cmp(&off(states[b].psi_rad).abs())
            })
            .unwrap_or(0);
        let calm = self.turn_rad != 0.0;
        let residual = off(states[k0].psi_rad);
        // Whole turns always come off; in calm air the residual too, with the positions.
        let psi0 = states[k0].psi_rad - if calm { 0.0 } else { residual };
        let calm_turn = if calm { -residual } else { 0.0 };
        let (s2, c2) = calm_turn.sin_cos();
        let (x0, y0) = (states[k0].x_m, states[k0].y_m);
        let shifted: Vec<State<f64>> = (0..=m)
            .map(|j| {
                let i = k0 + j;
                let (st, wrap) = if i <= m {
                    (states[i], 0.0)
                } else {
                    (states[i - m], sense * TAU)
                };
                let (dx, dy) = (st.x_m - x0, st.y_m - y0);
                State {
                    psi_rad: st.psi_rad + wrap - psi0,
                    x_m: dx * c2 + dy * s2,
                    y_m: dy * c2 - dx * s2,
                    ..st
                }
            })
            .collect();
        let controls = (0..m)
            .map(|j| {
                let mut u = c.controls[(k0 + j) % m];
                if self.mirror {
                    u.mu_rad = -u.mu_rad;
                }
                u
            })
            .collect();
        let applied = Symmetry {
            mirror: self.mirror,
            turn_rad: self.turn_rad + calm_turn,
        };
        let out = CycleSolution {
            states: shifted,
            controls,
            turn_sign: sense,
            multipliers: Default::default(),
            ..c.clone()
        };
        (out, applied)
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used)]
    use super::*;
    use crate::optim::search::reintegrate;
    use crate::optim::{solve_cycle, CycleProblem, OcpSettings, SqpSettings};
    use crate::physics::dynamics::Aircraft;
    use crate::physics::sun::paper_sun;
    use crate::physics::wind::{WindField, WindProfile};

    fn problem(v_ref_mps: f64, sun_dir: [f64; 3]) -> CycleProblem {
        let ac = Aircraft::paper();
        let mut ocp = OcpSettings::for_aircraft(&ac);
        ocp.nodes = 40;
        let wind = WindField::new(WindProfile::PowerLaw {
            v_ref_mps,
            h_ref_m: 20.0,
            exponent: 0.25,
        });
        let sun = paper_sun(45.0, 180.0, 17.0);
        let mut p = crate::optim::problem_with_sun(ac, wind, &sun, 1.0, ocp);
        p.sun_dir = sun_dir;
        p
    }

    fn norm(v: [f64; 3]) -> [f64; 3] {
        let n = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
        [v[0] / n, v[1] / n, v[2] / n]
    }

    fn check(from: &CycleProblem, sym: Symmetry) {
        let sqp = SqpSettings {
            multistart: false,
            ..SqpSettings::default()
        };
        let sol = solve_cycle(from, &sqp, None).unwrap();
        assert!(sol.converged, "{:?}", sol.status);
        let (mapped, applied) = sym.cycle(&sol);
        let mut to = from.clone();
        to.sun_dir = applied.vector(from.sun_dir);
        let half_interval = 0.5
            * sol
                .states
                .windows(2)
                .map(|w| (w[1].psi_rad - w[0].psi_rad).abs())
                .fold(0.0, f64::max)
            + 1e-9;
        assert!(mapped.states[0].psi_rad.abs() <= half_interval);
        assert!((applied.turn_rad - sym.turn_rad).abs() <= half_interval);
        assert!(mapped.states[0].x_m.abs() < 1e-9 && mapped.states[0].y_m.abs() < 1e-9);
        let a = reintegrate(from, &sol, 4);
        let b = reintegrate(&to, &mapped, 4);
        assert!(
            (a.avg_net_power_w - b.avg_net_power_w).abs() < 0.02,
            "{sym:?}: {} W against {} W",
            b.avg_net_power_w,
            a.avg_net_power_w
        );
        assert!(
            b.max_defect <= a.max_defect + 1e-9,
            "{sym:?}: defect {} (original {})",
            b.max_defect,
            a.max_defect
        );
        // Mapped back, it is the original cycle flown from another node.
        let back = mapped.states.iter().map(|s| s.h_m).fold(f64::NAN, f64::min);
        let orig = sol.states.iter().map(|s| s.h_m).fold(f64::NAN, f64::min);
        assert!((back - orig).abs() < 1e-9);
        // A warm solve of the mapped problem from it ends no worse (the start node differs, so
        // the solve may move on: the control-smoothness penalty does not wrap round).
        let re = solve_cycle(&to, &sqp, Some(&mapped)).unwrap();
        assert!(re.converged);
        assert!(
            re.avg_net_power_w >= sol.avg_net_power_w - 0.05,
            "{sym:?}: re-solved {} W, original {} W",
            re.avg_net_power_w,
            sol.avg_net_power_w
        );
    }

    #[test]
    fn a_mirrored_cycle_flies_the_same_energy_in_the_mirrored_sun() {
        let p = problem(8.0, norm([0.4, 0.7, 0.5]));
        check(
            &p,
            Symmetry {
                mirror: true,
                turn_rad: 0.0,
            },
        );
    }

    #[test]
    fn in_calm_air_a_turned_cycle_flies_the_same_energy_in_the_turned_sun() {
        let p = problem(0.0, norm([0.4, 0.7, 0.5]));
        for sym in [
            Symmetry {
                mirror: false,
                turn_rad: 1.1,
            },
            Symmetry {
                mirror: true,
                turn_rad: -2.3,
            },
        ] {
            check(&p, sym);
        }
    }

    #[test]
    fn the_vector_map_mirrors_then_turns() {
        let s = Symmetry {
            mirror: true,
            turn_rad: std::f64::consts::FRAC_PI_2,
        };
        // (1, 2, 3) mirrored is (1, -2, 3); heading of (1, -2) turned by 90 deg: (-2, -1).
        let v = s.vector([1.0, 2.0, 3.0]);
        assert!((v[0] + 2.0).abs() < 1e-12 && (v[1] + 1.0).abs() < 1e-12 && v[2] == 3.0);
    }
}
