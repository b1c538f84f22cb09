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

/// `shared/fixtures/` beside the repository.
pub fn fixtures_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../shared/fixtures")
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
