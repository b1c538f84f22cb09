//! Shared helpers for the integration tests.
#![allow(dead_code, clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::path::PathBuf;

/// `|expected - actual| <= abs + rel * |expected|`, with a labelled message.
#[track_caller]
pub fn assert_close(expected: f64, actual: f64, rel: f64, abs: f64, label: &str) {
    let tol = abs + rel * expected.abs();
    assert!(
        (expected - actual).abs() <= tol && actual.is_finite(),
        "{label}: expected {expected}, got {actual} (|diff| {} > tol {tol})",
        (expected - actual).abs()
    );
}

/// The repository's `tests/data/`, found from the crate being tested (the root package or
/// `sitl/`, which includes this module).
pub fn fixtures_dir() -> PathBuf {
    let manifest = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    manifest
        .ancestors()
        .map(|d| d.join("tests/data"))
        .find(|d| d.join("sun_spa.csv").is_file())
        .unwrap_or_else(|| manifest.join("tests/data"))
}

/// Load a JSON fixture.
pub fn fixture_json(name: &str) -> serde_json::Value {
    let p = fixtures_dir().join(name);
    let text = std::fs::read_to_string(&p).unwrap_or_else(|e| panic!("{}: {e}", p.display()));
    serde_json::from_str(&text).unwrap()
}

/// `params/` of the repository.
pub fn params_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("params")
}

/// A Python interpreter with pymavlink (and matplotlib) installed: a venv under the cargo
/// target directory, created on first use from PyPI (so a fresh machine passes), shared by
/// every test in the process. Set `DYNSOAR_PYTHON` to use another interpreter.
pub fn python_with_pymavlink() -> PathBuf {
    use std::process::Command;
    use std::sync::OnceLock;
    static PY: OnceLock<PathBuf> = OnceLock::new();
    PY.get_or_init(|| {
        if let Ok(p) = std::env::var("DYNSOAR_PYTHON") {
            return PathBuf::from(p);
        }
        let venv = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("pyvenv");
        let py = venv.join("bin/python");
        let ok = |py: &PathBuf| {
            Command::new(py)
                .args(["-c", "import pymavlink, matplotlib"])
                .status()
                .map(|s| s.success())
                .unwrap_or(false)
        };
        if ok(&py) {
            return py;
        }
        // A lock directory keeps concurrent test binaries from racing on the venv.
        let lock = venv.with_extension("lock");
        let mut waited = 0;
        while std::fs::create_dir(&lock).is_err() {
            std::thread::sleep(std::time::Duration::from_millis(500));
            waited += 1;
            if ok(&py) {
                return py;
            }
            if waited > 1200 {
                let _ = std::fs::remove_dir(&lock);
            }
        }
        if !ok(&py) {
            let st = Command::new("python3")
                .args(["-m", "venv"])
                .arg(&venv)
                .status()
                .expect("python3 -m venv");
            assert!(st.success(), "python3 -m venv failed");
            let st = Command::new(venv.join("bin/pip"))
                .args([
                    "install",
                    "-q",
                    "--disable-pip-version-check",
                    "pymavlink",
                    "matplotlib",
                ])
                .status()
                .expect("pip install pymavlink");
            assert!(st.success(), "pip install pymavlink matplotlib failed");
        }
        let _ = std::fs::remove_dir(&lock);
        assert!(ok(&py), "pymavlink not importable in {}", py.display());
        py
    })
    .clone()
}
