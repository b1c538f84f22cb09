//! `dynsoar optimize --export-ocp FILE` (src/optim/export.rs): the exported transcription
//! round-trips through JSON with the documented keys, a `z0` of length `9 M + 7`, bounds and
//! scales of that length, and reference rows that the Rust model reproduces from the parsed
//! `z0`. (The IPOPT peer itself, tools/ipopt_peer.py, needs casadi and is not run in CI.)
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use dynsoar::optim::export::{export_ocp, EXPORT_KEYS};
use dynsoar::optim::transcription::Transcription;
use dynsoar::optim::{CycleProblem, OcpSettings};
use dynsoar::physics::dynamics::{Aircraft, FlightModel};
use dynsoar::physics::wind::{WindField, WindProfile};
use serde_json::Value;

fn nums(v: &Value) -> Vec<f64> {
    v.as_array()
        .expect("array")
        .iter()
        .map(|x| x.as_f64().expect("number"))
        .collect()
}

fn check_doc(doc: &Value, m: usize) {
    for k in EXPORT_KEYS {
        assert!(doc.get(k).is_some(), "missing key {k}");
    }
    assert_eq!(doc["format"], "dynsoar-ocp");
    let n = 9 * m + 7;
    assert_eq!(doc["ocp"]["nodes"].as_u64(), Some(m as u64));
    assert_eq!(doc["transcription"]["n"].as_u64(), Some(n as u64));
    assert_eq!(nums(&doc["z0"]).len(), n);
    assert_eq!(nums(&doc["transcription"]["scale"]).len(), n);
    for key in ["lb", "ub"] {
        let b = doc["transcription"][key].as_array().unwrap();
        assert_eq!(b.len(), n, "{key}");
        // Unbounded exactly for psi, x and y (null), everything else a number.
        for (j, v) in b.iter().enumerate() {
            let free = j < 9 * m + 6 && matches!(j % 9, 1 | 4 | 5);
            assert_eq!(v.is_null(), free, "{key}[{j}] = {v}");
        }
    }
    for k in [
        "aircraft",
        "wind",
        "rho_kg_m3",
        "g_mps2",
        "wind_floor_min_m",
    ] {
        assert!(doc["model"].get(k).is_some(), "model.{k}");
    }
    for k in [
        "mass_kg",
        "wing_span_m",
        "wing_area_m2",
        "cd0",
        "k_d",
        "solar",
    ] {
        assert!(doc["model"]["aircraft"].get(k).is_some(), "aircraft.{k}");
    }
    assert_eq!(nums(&doc["sun"]["sun_dir"]).len(), 3);
    assert!(doc["transcription"]["thrust_reg"].as_f64().unwrap() > 0.0);
    assert_eq!(nums(&doc["transcription"]["rate_coefs"]).len(), 3);
    let refs = doc["reference"].as_array().unwrap();
    assert_eq!(refs.len(), 2);
    let n_eq = doc["transcription"]["n_eq"].as_u64().unwrap() as usize;
    let n_in = doc["transcription"]["n_ineq"].as_u64().unwrap() as usize;
    assert_eq!(n_eq, 6 * m + 9);
    for r in refs {
        assert_eq!(nums(&r["z"]).len(), n);
        assert_eq!(nums(&r["c"]).len(), n_eq);
        assert_eq!(nums(&r["g"]).len(), n_in);
        assert!(r["f"].as_f64().unwrap().is_finite());
    }
    assert_eq!(nums(&refs[0]["z"]), nums(&doc["z0"]));
    assert_ne!(nums(&refs[1]["z"]), nums(&doc["z0"]));
}

fn paper_problem(m: usize) -> CycleProblem {
    let ac = Aircraft::paper();
    let mut ocp = OcpSettings::for_aircraft(&ac);
    ocp.nodes = m;
    CycleProblem {
        model: FlightModel::new(ac, WindField::new(WindProfile::PAPER)),
        sun_dir: [-0.28, -0.92, 0.28],
        i1_w: 138.0,
        ocp,
    }
}

#[test]
fn library_export_round_trips_and_its_reference_is_reproducible() {
    let m = 24;
    let p = paper_problem(m);
    let text = serde_json::to_string(&export_ocp(&p, -1.0)).unwrap();
    let doc: Value = serde_json::from_str(&text).unwrap();
    check_doc(&doc, m);
    assert_eq!(doc["ocp"]["turn_sign"].as_f64(), Some(-1.0));
    assert_eq!(doc["model"]["wind"]["profile"]["model"], "power_law");
    // The parsed z0 and reference rows are what the Rust transcription gives there.
    let tr = Transcription::new(&p, -1.0);
    let z0 = nums(&doc["z0"]);
    let (f, c, g) = tr.eval(&z0);
    let r = &doc["reference"][0];
    let close = |a: f64, b: f64| (a - b).abs() <= 1e-12 * a.abs().max(b.abs()).max(1.0);
    assert!(close(f, r["f"].as_f64().unwrap()));
    for (a, b) in c.iter().zip(nums(&r["c"])) {
        assert!(close(*a, b), "{a} {b}");
    }
    for (a, b) in g.iter().zip(nums(&r["g"])) {
        assert!(close(*a, b), "{a} {b}");
    }
    // The initial circle turns the requested way and closes one full turn.
    let psi_m = z0[9 * m + 1] - z0[1];
    assert!(close(psi_m, -std::f64::consts::TAU), "{psi_m}");
}

#[test]
fn cli_writes_the_export_then_solves() {
    let dir = std::env::temp_dir().join(format!("dynsoar_export_{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("ocp.json");
    let m = 16;
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_dynsoar"))
        .args(["optimize", "--single-start", "--json", "--no-ds", "--nodes"])
        .arg(m.to_string())
        .arg("--export-ocp")
        .arg(&path)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    // It still solves and prints the usual JSON.
    let sol: Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(sol["nodes"].as_u64(), Some(m as u64));
    let doc: Value = serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap();
    check_doc(&doc, m);
    assert_eq!(doc["model"]["wind"]["profile"]["model"], "calm");
    assert!(doc["sqp"]["tol_kkt"].as_f64().unwrap() > 0.0);
    std::fs::remove_dir_all(&dir).ok();
}
