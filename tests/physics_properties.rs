//! Physics properties of the models that could fail: energy closure (eq. 14), the extremes of
//! eq. 20 (eq. 21), the best bank of eq. 25, eq. 22's I_1 for both solar readings, and two
//! closed-form flights (a steady level coordinated turn and a still-air glide).
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]
mod common;
use common::{assert_close, params_dir};
use dynsoar::config::aircraft;
use dynsoar::physics::dynamics::{Aircraft, Control, FlightModel, State};
use dynsoar::physics::integrate::rk4_step;
use dynsoar::physics::solar::{best_bank_factor, cos_incidence};
use dynsoar::physics::sun::paper_sun;
use dynsoar::physics::wind::{WindField, WindProfile};
use std::f64::consts::{FRAC_PI_2, FRAC_PI_4, PI};

/// A small deterministic generator (no extra dependency).
struct Lcg(u64);
impl Lcg {
    fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        lo + (hi - lo) * ((self.0 >> 11) as f64 / (1u64 << 53) as f64)
    }
}

#[test]
fn mechanical_energy_rate_equals_eq14_along_random_rk4_trajectories() {
    let mut rng = Lcg(7);
    for profile in [
        WindProfile::PAPER,
        WindProfile::PowerLaw {
            v_ref_mps: 12.0,
            h_ref_m: 20.0,
            exponent: 0.6,
        },
        WindProfile::Log {
            v_ref_mps: 8.0,
            h_ref_m: 20.0,
            roughness_m: 0.05,
        },
    ] {
        let m = FlightModel::new(Aircraft::paper(), WindField::new(profile));
        let sun = paper_sun(45.0, 180.0, 15.0).dir_wind_frame(0.0);
        for _ in 0..20 {
            let mut x = [
                rng.uniform(12.0, 25.0),
                rng.uniform(-PI, PI),
                rng.uniform(-0.5, 0.5),
                rng.uniform(3.0, 40.0),
                0.0,
                0.0,
            ];
            let u = Control::from_array([
                rng.uniform(-1.0, 1.0),
                rng.uniform(0.1, 1.2),
                rng.uniform(0.0, 20.0),
            ]);
            for _ in 0..50 {
                let s = State::from_array(x);
                let r = m.rates(&s, &u);
                // dE/dt from the state rates, eq. 11: m g dh/dt + m V dV/dt.
                let mass = m.aircraft.mass_kg;
                let e_dot = mass * m.g_mps2 * r.h_m + mass * s.v_mps * r.v_mps;
                let p = m.powers(&s, &u, sun, 100.0);
                let rhs = p.mechanical_rate_w();
                let scale = p.drag_w.abs() + p.thrust_w.abs() + p.wind_w.abs();
                assert!(
                    (e_dot - rhs).abs() <= 1e-9 * scale,
                    "dE/dt {e_dot} vs P_wind - P_D + P_T {rhs} at {x:?}"
                );
                x = rk4_step(|z| m.rates(&State::from_array(*z), &u).to_array(), &x, 0.02);
                if x[3] < 1.0 || x[0] < 8.0 {
                    break;
                }
            }
        }
    }
}

#[test]
fn wind_power_extremes_at_the_eq21_attitudes() {
    let m = FlightModel::new(Aircraft::paper(), WindField::new(WindProfile::PAPER));
    let v = 21.0;
    let h = 10.0;
    let grad = m.wind.gradient_per_s(h);
    let expected = 0.5 * grad * m.aircraft.mass_kg * v * v; // eq. 21
    let u = Control::from_array([0.0, 0.5, 0.0]);
    let p_at = |psi: f64, gamma: f64| {
        m.powers(
            &State::from_array([v, psi, gamma, h, 0.0, 0.0]),
            &u,
            [0.0, 0.0, 1.0],
            0.0,
        )
        .wind_w
    };
    // Brute force over a 0.5 deg grid.
    let (mut best, mut worst) = ((f64::MIN, 0.0, 0.0), (f64::MAX, 0.0, 0.0));
    for i in 0..720 {
        for j in 0..=360 {
            let psi = -PI + i as f64 * PI / 360.0;
            let gamma = -FRAC_PI_2 + j as f64 * PI / 360.0;
            let p = p_at(psi, gamma);
            if p > best.0 {
                best = (p, psi, gamma);
            }
            if p < worst.0 {
                worst = (p, psi, gamma);
            }
        }
    }
    assert_close(expected, best.0, 1e-9, 1e-9, "max P_wind = eq. 21");
    assert_close(-expected, worst.0, 1e-9, 1e-9, "min P_wind");
    assert_close(
        expected,
        p_at(-FRAC_PI_2, FRAC_PI_4),
        1e-12,
        1e-12,
        "upwind climb at 45 deg",
    );
    assert_close(
        expected,
        p_at(FRAC_PI_2, -FRAC_PI_4),
        1e-12,
        1e-12,
        "downwind dive at 45 deg",
    );
    // The grid maximum is one of the two eq. 21 attitudes.
    let near = |psi: f64, gamma: f64| (best.1 - psi).abs() < 1e-9 && (best.2 - gamma).abs() < 1e-9;
    assert!(
        near(-FRAC_PI_2, FRAC_PI_4) || near(FRAC_PI_2, -FRAC_PI_4),
        "{best:?}"
    );
}

#[test]
fn best_bank_solar_factor_is_eq25_against_brute_force() {
    let mut rng = Lcg(11);
    for (day, t) in [
        (180.0, 6.0),
        (180.0, 12.0),
        (180.0, 18.0),
        (0.0, 10.0),
        (90.0, 15.5),
    ] {
        let sun = paper_sun(45.0, day, t).dir_wind_frame(0.0);
        for _ in 0..40 {
            let psi = rng.uniform(-PI, PI);
            let gamma = rng.uniform(-1.2, 1.2);
            let (factor, mu_best) = best_bank_factor(sun, psi, gamma);
            let mut brute = f64::MIN;
            for k in 0..=72000 {
                let mu = -PI + k as f64 * 2.0 * PI / 72000.0;
                brute = brute.max(cos_incidence(sun, psi, gamma, mu));
            }
            assert_close(brute, factor, 1e-6, 1e-7, "sqrt(A^2+B^2)");
            assert_close(
                factor,
                cos_incidence(sun, psi, gamma, mu_best),
                1e-12,
                1e-12,
                "at the best bank",
            );
        }
    }
}

#[test]
fn i1_for_both_solar_readings_at_day_180_noon() {
    let noon = paper_sun(45.0, 180.0, 12.0);
    let t1 = aircraft::load(&params_dir().join("aircraft/paper_glider.toml")).unwrap();
    let alt = aircraft::load(&params_dir().join("aircraft/paper_glider_i1_553.toml")).unwrap();
    // Section 3.3: I_1 = 553.8 W (the 0.64 reading); Table 1's 0.16 gives 138.5 W
    // (docs/paper-notes.md).
    assert_close(
        553.8,
        alt.solar.i1_w(noon.irradiance_w_m2, alt.wing_area_m2),
        0.0,
        0.05,
        "I_1 0.64",
    );
    assert_close(
        138.5,
        t1.solar.i1_w(noon.irradiance_w_m2, t1.wing_area_m2),
        0.0,
        0.05,
        "I_1 0.16",
    );
    assert_close(1321.97, noon.irradiance_w_m2, 0.0, 0.01, "I_0 day 180");
}

#[test]
fn steady_level_coordinated_turn_matches_closed_form() {
    let m = FlightModel::new(Aircraft::paper(), WindField::new(WindProfile::Calm));
    let a = &m.aircraft;
    let (v, mu) = (16.0, 30f64.to_radians());
    let qs = 0.5 * m.rho_kg_m3 * a.wing_area_m2 * v * v;
    let cl = a.mass_kg * m.g_mps2 / (qs * mu.cos());
    let drag = qs * (a.cd0 + a.k_d * cl * cl);
    let u = Control::from_array([mu, cl, drag]);
    let mut x = [v, 0.0, 0.0, 20.0, 0.0, 0.0];
    let turn_rate = m.g_mps2 * mu.tan() / v;
    let radius = v * v / (m.g_mps2 * mu.tan());
    let t_end = 2.0 * PI / turn_rate;
    let n = 2000;
    let dt = t_end / n as f64;
    let mut max_dev: f64 = 0.0;
    for _ in 0..n {
        x = rk4_step(|z| m.rates(&State::from_array(*z), &u).to_array(), &x, dt);
        // Centre of the turn at (radius, 0): psi from +y toward +x, turning toward +x.
        let r = ((x[4] - radius).powi(2) + x[5].powi(2)).sqrt();
        max_dev = max_dev.max((r - radius).abs());
    }
    assert_close(v, x[0], 0.0, 1e-9, "speed held");
    assert_close(20.0, x[3], 0.0, 1e-9, "height held");
    assert_close(
        2.0 * PI,
        x[1],
        1e-9,
        1e-9,
        "one full turn in 2 pi V / (g tan mu)",
    );
    assert!(
        max_dev < 1e-6 * radius,
        "radius V^2/(g tan mu) = {radius}, deviation {max_dev}"
    );
    assert!(
        x[4].abs() < 1e-6 && x[5].abs() < 1e-6,
        "back at the start {x:?}"
    );
}

#[test]
fn still_air_glide_matches_closed_form() {
    let m = FlightModel::new(Aircraft::paper(), WindField::new(WindProfile::Calm));
    let a = &m.aircraft;
    let cl = 0.8;
    let cd = a.cd0 + a.k_d * cl * cl;
    let gamma = -(cd / cl).atan(); // tan(gamma) = -D/L
    let v = (2.0 * a.mass_kg * m.g_mps2 * gamma.cos() / (m.rho_kg_m3 * a.wing_area_m2 * cl)).sqrt();
    let u = Control::from_array([0.0, cl, 0.0]);
    let mut x = [v, 0.3, gamma, 50.0, 0.0, 0.0];
    let t = 20.0;
    for _ in 0..400 {
        x = rk4_step(
            |z| m.rates(&State::from_array(*z), &u).to_array(),
            &x,
            t / 400.0,
        );
    }
    assert_close(v, x[0], 0.0, 1e-9, "glide speed");
    assert_close(gamma, x[2], 0.0, 1e-9, "glide angle atan(-C_D/C_L)");
    assert_close(
        50.0 + v * gamma.sin() * t,
        x[3],
        0.0,
        1e-7,
        "sink rate V sin(gamma)",
    );
    assert_close(
        v * gamma.cos() * t,
        (x[4].powi(2) + x[5].powi(2)).sqrt(),
        0.0,
        1e-7,
        "ground distance",
    );
}

#[test]
fn dual_number_jacobian_of_eq7_matches_central_differences() {
    use nalgebra::SVector;
    use num_dual::{jacobian, DualSVec64};
    let m = FlightModel::new(Aircraft::paper(), WindField::new(WindProfile::PAPER));
    let f = |z: SVector<DualSVec64<9>, 9>| {
        let x = State::from_array([z[0], z[1], z[2], z[3], z[4], z[5]]);
        let u = Control::from_array([z[6], z[7], z[8]]);
        SVector::from(m.rates(&x, &u).to_array())
    };
    let f64f = |z: [f64; 9]| {
        let x = State::from_array([z[0], z[1], z[2], z[3], z[4], z[5]]);
        let u = Control::from_array([z[6], z[7], z[8]]);
        m.rates(&x, &u).to_array()
    };
    let mut rng = Lcg(3);
    for _ in 0..50 {
        let z: [f64; 9] = [
            rng.uniform(10.0, 25.0),
            rng.uniform(-PI, PI),
            rng.uniform(-0.6, 0.6),
            rng.uniform(2.0, 30.0),
            rng.uniform(-50.0, 50.0),
            rng.uniform(-50.0, 50.0),
            rng.uniform(-1.0, 1.0),
            rng.uniform(0.0, 1.5),
            rng.uniform(0.0, 30.0),
        ];
        let (_, jac) = jacobian(f, SVector::from(z));
        for j in 0..9 {
            let h = 1e-6 * (1.0 + z[j].abs());
            let (mut zp, mut zm) = (z, z);
            zp[j] += h;
            zm[j] -= h;
            let (fp, fm) = (f64f(zp), f64f(zm));
            for i in 0..6 {
                let fd = (fp[i] - fm[i]) / (2.0 * h);
                assert_close(fd, jac[(i, j)], 1e-5, 1e-6, &format!("d f{i} / d z{j}"));
            }
        }
    }
}
