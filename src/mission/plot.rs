//! PNG figures with plotters: heat maps (Figs. 6-8, 11), line charts (Figs. 9-10, 12, 17,
//! 19-23) and cycle trajectories (Fig. 18).
//!
//! The drawing needs the feature `plot` (plotters and its font stack). Without it (the
//! companion board's build: `--no-default-features --features runtime,cli`) the same functions
//! exist and return [`PlotError`] with [`PlotError::is_disabled`] true; [`figure`] turns that
//! into a note on stderr so a command that writes a figure beside its data still does the rest.

#[cfg(not(feature = "plot"))]
use crate::mission::attitude::AttitudeMap;
#[cfg(not(feature = "plot"))]
use crate::mission::cycle::TrajPoint;
use std::path::Path;

#[cfg(feature = "plot")]
mod draw;
#[cfg(feature = "plot")]
pub use draw::{heatmap, lines, trajectories};

/// True when this build draws figures (feature `plot`).
pub const ENABLED: bool = cfg!(feature = "plot");

/// What [`PlotError::message`] says in a build without the feature `plot`.
pub const DISABLED: &str = "built without the plot feature";

/// A plotting failure (file or font), as text.
#[derive(Debug, thiserror::Error)]
#[error("plot {path}: {message}")]
pub struct PlotError {
    /// Output file.
    pub path: String,
    /// What failed.
    pub message: String,
}

impl PlotError {
    /// The error of every drawing function in a build without the feature `plot`.
    pub fn disabled(path: &Path) -> Self {
        err(path, DISABLED)
    }

    /// True when nothing was drawn because the build has no `plot` feature.
    pub fn is_disabled(&self) -> bool {
        self.message == DISABLED
    }
}

fn err(path: &Path, e: impl std::fmt::Display) -> PlotError {
    PlotError {
        path: path.display().to_string(),
        message: e.to_string(),
    }
}

/// A figure a command writes beside its data: `Ok(true)` when drawn; in a build without the
/// feature `plot`, a note on stderr and `Ok(false)`; any other failure as it was.
pub fn figure(drawn: Result<(), PlotError>) -> Result<bool, PlotError> {
    match drawn {
        Ok(()) => Ok(true),
        Err(e) if e.is_disabled() => {
            eprintln!("note: figure {} skipped: {DISABLED}", e.path);
            Ok(false)
        }
        Err(e) => Err(e),
    }
}

/// A named line series.
#[derive(Debug, Clone)]
pub struct Series {
    /// Legend label.
    pub label: String,
    /// Points `(x, y)`.
    pub points: Vec<(f64, f64)>,
}

impl Series {
    /// A series from a label and points.
    pub fn new(label: impl Into<String>, points: Vec<(f64, f64)>) -> Self {
        Series {
            label: label.into(),
            points,
        }
    }
}

/// A line chart of several series (needs the feature `plot`).
#[cfg(not(feature = "plot"))]
pub fn lines(
    path: &Path,
    _title: &str,
    _x_label: &str,
    _y_label: &str,
    _series: &[Series],
) -> Result<(), PlotError> {
    Err(PlotError::disabled(path))
}

/// A heat map of an attitude map (needs the feature `plot`).
#[cfg(not(feature = "plot"))]
pub fn heatmap(path: &Path, _title: &str, _m: &AttitudeMap) -> Result<(), PlotError> {
    Err(PlotError::disabled(path))
}

/// 3-D cycle trajectories (needs the feature `plot`).
#[cfg(not(feature = "plot"))]
pub fn trajectories(
    path: &Path,
    _title: &str,
    _cycles: &[(String, Vec<TrajPoint>)],
) -> Result<(), PlotError> {
    Err(PlotError::disabled(path))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn figure_skips_only_the_disabled_error() {
        let p = Path::new("out/x.png");
        assert!(matches!(figure(Ok(())), Ok(true)));
        assert!(matches!(figure(Err(PlotError::disabled(p))), Ok(false)));
        let other = err(p, "no such directory");
        assert!(!other.is_disabled());
        assert!(figure(Err(other)).is_err());
        assert_eq!(
            PlotError::disabled(p).to_string(),
            "plot out/x.png: built without the plot feature"
        );
    }

    #[test]
    fn the_drawing_functions_answer_as_the_feature_says() {
        let dir = std::env::temp_dir().join(format!("dynsoar-plot-{}", std::process::id()));
        let _ = std::fs::create_dir_all(&dir);
        let png = dir.join("lines.png");
        let r = lines(
            &png,
            "t",
            "x",
            "y",
            &[Series::new("a", vec![(0.0, 0.0), (1.0, 1.0)])],
        );
        if ENABLED {
            // The font may be missing on a bare machine; the stub's error must not appear.
            assert!(r.as_ref().map_or_else(|e| !e.is_disabled(), |()| true));
        } else {
            assert!(r.is_err_and(|e| e.is_disabled()));
        }
        let _ = std::fs::remove_dir_all(&dir);
    }
}
