//! Parameter files: TOML loaded with serde into typed structs (`deny_unknown_fields`), then
//! validated. Every error names the file, the key and, for range errors, the allowed range.
//!
//! | directory under `params/` | struct | loader |
//! |---|---|---|
//! | `aircraft/` | [`aircraft::AircraftFile`] | [`aircraft::load`] |
//! | `environment/` | [`environment::EnvironmentFile`] | [`environment::load`] |
//! | `solver/` | solver settings | [`solver::load`] |
//! | `sitl/` | SITL scenario | [`scenario::load`] |
//! | `companion/` | companion settings | [`companion::load`] |

pub mod aircraft;
pub mod companion;
pub mod environment;
pub mod scenario;
pub mod solver;

pub use environment::problem_from_files;

use serde::de::DeserializeOwned;
use std::path::{Path, PathBuf};

/// Why a parameter file was refused.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ConfigError {
    /// The file could not be read.
    #[error("{path}: cannot read parameter file: {source}")]
    Io {
        /// File.
        path: PathBuf,
        /// Cause.
        source: std::io::Error,
    },
    /// TOML syntax, an unknown key, a missing key or a wrong type.
    #[error("{path}: {message}")]
    Parse {
        /// File.
        path: PathBuf,
        /// The parser's message (it names the key and the line).
        message: String,
    },
    /// A value outside its physical range.
    #[error("{path}: key `{key}` = {value} is out of range; allowed {min} ..= {max}{unit}")]
    Range {
        /// File.
        path: PathBuf,
        /// Dotted key.
        key: String,
        /// Value found.
        value: f64,
        /// Smallest allowed value.
        min: f64,
        /// Largest allowed value.
        max: f64,
        /// Unit suffix for the message (e.g. " m/s"), may be empty.
        unit: &'static str,
    },
    /// Any other inconsistency, with the key it concerns.
    #[error("{path}: key `{key}`: {message}")]
    Invalid {
        /// File.
        path: PathBuf,
        /// Dotted key.
        key: String,
        /// What is wrong.
        message: String,
    },
    /// The kind of a parameter file could not be told from its directory.
    #[error("{path}: cannot tell the kind of parameter file; put it under params/<kind>/ or pass --kind (one of: aircraft, environment, solver, sitl, companion)")]
    UnknownKind {
        /// File.
        path: PathBuf,
    },
}

/// Read and parse a TOML file into `T`.
pub fn read_toml<T: DeserializeOwned>(path: &Path) -> Result<T, ConfigError> {
    let text = std::fs::read_to_string(path).map_err(|source| ConfigError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    parse_toml(path, &text)
}

/// Parse TOML text (named `path` in messages) into `T`.
pub fn parse_toml<T: DeserializeOwned>(path: &Path, text: &str) -> Result<T, ConfigError> {
    toml::from_str(text).map_err(|e| {
        let detail = e.message().trim_end().to_string();
        let message = match e.span().and_then(|sp| key_at(text, sp.start)) {
            Some((key, line)) => format!("key `{key}` (line {line}): {detail}"),
            None => detail.replace("missing field", "missing key"),
        };
        ConfigError::Parse {
            path: path.to_path_buf(),
            message,
        }
    })
}

/// The dotted key (with its enclosing `[table]`) of the `key = value` line holding byte
/// `offset`, and the 1-based line number.
fn key_at(text: &str, offset: usize) -> Option<(String, usize)> {
    let offset = offset.min(text.len());
    let line_start = text[..offset].rfind('\n').map(|i| i + 1).unwrap_or(0);
    let line_no = text[..line_start].matches('\n').count() + 1;
    let line = text[line_start..].lines().next()?;
    let (key, _) = line.split_once('=')?;
    let key = key.trim().trim_matches('"');
    if key.is_empty() || key.starts_with('#') || key.starts_with('[') {
        return None;
    }
    let table = text[..line_start]
        .lines()
        .rev()
        .map(str::trim)
        .find(|l| l.starts_with('[') && l.ends_with(']'))
        .map(|l| l.trim_matches(|c| c == '[' || c == ']').trim().to_string());
    Some((
        match table {
            Some(t) if !t.is_empty() => format!("{t}.{key}"),
            _ => key.to_string(),
        },
        line_no,
    ))
}

/// A range checker bound to one file.
pub struct Checker<'a> {
    path: &'a Path,
}

impl<'a> Checker<'a> {
    /// Checks for `path`.
    pub fn new(path: &'a Path) -> Self {
        Checker { path }
    }

    /// `value` must be finite and in `min ..= max`.
    pub fn range(
        &self,
        key: &str,
        value: f64,
        min: f64,
        max: f64,
        unit: &'static str,
    ) -> Result<(), ConfigError> {
        if value.is_finite() && value >= min && value <= max {
            Ok(())
        } else {
            Err(ConfigError::Range {
                path: self.path.to_path_buf(),
                key: key.to_string(),
                value,
                min,
                max,
                unit,
            })
        }
    }

    /// An inconsistency error for `key`.
    pub fn invalid(&self, key: &str, message: impl Into<String>) -> ConfigError {
        ConfigError::Invalid {
            path: self.path.to_path_buf(),
            key: key.to_string(),
            message: message.into(),
        }
    }
}

/// Kinds of parameter file.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "cli", derive(clap::ValueEnum))]
pub enum FileKind {
    /// `params/aircraft/*.toml`.
    Aircraft,
    /// `params/environment/*.toml`.
    Environment,
    /// `params/solver/*.toml`.
    Solver,
    /// `params/sitl/*.toml` (SITL scenarios).
    Sitl,
    /// `params/companion/*.toml`.
    Companion,
}

impl FileKind {
    /// Tell the kind from the parent directory's name.
    pub fn from_path(path: &Path) -> Option<FileKind> {
        let dir = path.parent()?.file_name()?.to_str()?;
        match dir {
            "aircraft" => Some(FileKind::Aircraft),
            "environment" => Some(FileKind::Environment),
            "solver" => Some(FileKind::Solver),
            "sitl" => Some(FileKind::Sitl),
            "companion" => Some(FileKind::Companion),
            _ => None,
        }
    }
}

/// Load and validate a parameter file of any kind; returns a one-line description.
pub fn check_file(path: &Path, kind: Option<FileKind>) -> Result<String, ConfigError> {
    let kind =
        kind.or_else(|| FileKind::from_path(path))
            .ok_or_else(|| ConfigError::UnknownKind {
                path: path.to_path_buf(),
            })?;
    Ok(match kind {
        FileKind::Aircraft => format!("aircraft `{}`", aircraft::load(path)?.name),
        FileKind::Environment => format!("environment `{}`", environment::load(path)?.name),
        FileKind::Solver => {
            solver::load(path)?;
            "solver settings".to_string()
        }
        FileKind::Sitl => {
            scenario::load(path)?;
            "SITL scenario".to_string()
        }
        FileKind::Companion => {
            companion::load(path)?;
            "companion settings".to_string()
        }
    })
}

/// The repository's `params/` directory at build time (for embedded defaults and tests).
pub fn repo_params_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("params")
}
