//! The classical fourth-order Runge-Kutta integrator (eq. 34), used by the optimiser's
//! shooting, the SITL plant and every simulation.

use super::dynamics::{Control, FlightModel, State};
use super::energy::EnergyTotals;
use super::Scalar;

/// One RK4 step of `dx/dt = f(x)` with step `dt` (eq. 34):
/// `x+ = x + (k1 + 2 k2 + 2 k3 + k4) dt / 6`.
pub fn rk4_step<S: Scalar, const N: usize>(
    f: impl Fn(&[S; N]) -> [S; N],
    x: &[S; N],
    dt: S,
) -> [S; N] {
    let add = |a: &[S; N], k: &[S; N], s: S| -> [S; N] {
        let mut out = *a;
        for i in 0..N {
            out[i] = a[i] + k[i] * s;
        }
        out
    };
    let half = dt * 0.5;
    let k1 = f(x);
    let k2 = f(&add(x, &k1, half));
    let k3 = f(&add(x, &k2, half));
    let k4 = f(&add(x, &k3, dt));
    let mut out = *x;
    let sixth = dt * (1.0 / 6.0);
    for i in 0..N {
        out[i] = x[i] + (k1[i] + (k2[i] + k3[i]) * 2.0 + k4[i]) * sixth;
    }
    out
}

/// The flight state augmented with the energy integrals `[E_sun, E_T, E_wind, E_D]`, J.
pub type Augmented<S> = [S; 10];

/// Right-hand side of eq. 7 augmented with the power terms of eqs. 14, 20, 22.
pub fn augmented_rates<S: Scalar>(
    model: &FlightModel,
    z: &Augmented<S>,
    u: &Control<S>,
    sun_dir: [f64; 3],
    i1_w: f64,
) -> Augmented<S> {
    let x = State::from_array([z[0], z[1], z[2], z[3], z[4], z[5]]);
    let r = model.rates(&x, u).to_array();
    let p = model.powers(&x, u, sun_dir, i1_w);
    [
        r[0], r[1], r[2], r[3], r[4], r[5], p.sun_w, p.thrust_w, p.wind_w, p.drag_w,
    ]
}

/// Integrate eq. 7 over `duration_s` with `substeps` RK4 steps at a constant control,
/// returning the final state and the energy integrals over the interval.
pub fn integrate_interval<S: Scalar>(
    model: &FlightModel,
    x0: &State<S>,
    u: &Control<S>,
    duration_s: S,
    substeps: usize,
    sun_dir: [f64; 3],
    i1_w: f64,
) -> (State<S>, [S; 4]) {
    let n = substeps.max(1);
    let dt = duration_s * (1.0 / n as f64);
    let a = x0.to_array();
    let zero = S::from(0.0);
    let mut z: Augmented<S> = [a[0], a[1], a[2], a[3], a[4], a[5], zero, zero, zero, zero];
    for _ in 0..n {
        z = rk4_step(|zz| augmented_rates(model, zz, u, sun_dir, i1_w), &z, dt);
    }
    (
        State::from_array([z[0], z[1], z[2], z[3], z[4], z[5]]),
        [z[6], z[7], z[8], z[9]],
    )
}

/// Convenience for `f64`: the final state and [`EnergyTotals`] over one interval.
pub fn integrate_interval_f64(
    model: &FlightModel,
    x0: &State<f64>,
    u: &Control<f64>,
    duration_s: f64,
    substeps: usize,
    sun_dir: [f64; 3],
    i1_w: f64,
) -> (State<f64>, EnergyTotals) {
    let (x, e) = integrate_interval(model, x0, u, duration_s, substeps, sun_dir, i1_w);
    (x, EnergyTotals::from_array(e))
}
