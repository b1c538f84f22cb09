//! `params/solver/*.toml`: the default file loads and matches the library defaults; unknown
//! keys and out-of-range values are refused with the key named.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

mod common;

use dynsoar::config::solver;
use dynsoar::optim::{OcpSettings, SqpSettings};
use dynsoar::physics::dynamics::Aircraft;

#[test]
fn default_file_matches_the_library_defaults() {
    let f = solver::load(&common::params_dir().join("solver/default.toml")).unwrap();
    let ac = Aircraft::paper();
    let a = f.ocp_settings(&ac);
    let b = OcpSettings::for_aircraft(&ac);
    assert_eq!(a.nodes, b.nodes);
    assert_eq!(a.substeps, b.substeps);
    assert_eq!(a.h_min_m, b.h_min_m);
    assert_eq!((a.tf_min_s, a.tf_max_s), (b.tf_min_s, b.tf_max_s));
    assert_eq!(a.thrust_max_n, ac.thrust_max_n);
    let s = f.sqp_settings();
    let d = SqpSettings::default();
    assert_eq!(
        (s.max_iter, s.tol_kkt, s.tol_feas, s.hessian_every),
        (d.max_iter, d.tol_kkt, d.tol_feas, d.hessian_every)
    );
    assert!(solver::load_or_default(None).is_ok());
}

#[test]
fn bad_files_are_refused_naming_the_key() {
    let dir = std::env::temp_dir().join(format!("dynsoar_solver_cfg_{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    for (text, key) in [
        ("[ocp]\nnodez = 30\n", "nodez"),
        ("[ocp]\nnodes = 3\n", "ocp.nodes"),
        ("[sqp]\ntol_kkt = -1.0\n", "sqp.tol_kkt"),
        ("[sqp]\nhessian_every = 0\n", "sqp.hessian_every"),
        ("[ocp]\ntf_min_s = 20.0\ntf_max_s = 10.0\n", "ocp.tf_min_s"),
        ("[foo]\n", "foo"),
    ] {
        let p = dir.join("s.toml");
        std::fs::write(&p, text).unwrap();
        let e = solver::load(&p).unwrap_err().to_string();
        assert!(e.contains(key), "{text:?}: {e}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn the_solver_refuses_settings_out_of_range_naming_the_field() {
    assert!(SqpSettings::default().validate().is_ok());
    for (s, key) in [
        (
            SqpSettings {
                tol_kkt: f64::NAN,
                ..SqpSettings::default()
            },
            "tol_kkt",
        ),
        (
            SqpSettings {
                max_iter: 0,
                ..SqpSettings::default()
            },
            "max_iter",
        ),
        (
            SqpSettings {
                hessian_every: 0,
                ..SqpSettings::default()
            },
            "hessian_every",
        ),
    ] {
        assert_eq!(s.validate().unwrap_err().key, key);
        let p = dynsoar::config::problem_from_files(
            &dynsoar::config::aircraft::load_or_default(None).unwrap(),
            &dynsoar::config::environment::load_or_default(None).unwrap(),
            OcpSettings::for_aircraft(&Aircraft::paper()),
        );
        let e = dynsoar::optim::solve_cycle(&p, &s, None).unwrap_err();
        assert!(e.to_string().contains(key), "{e}");
    }
}
