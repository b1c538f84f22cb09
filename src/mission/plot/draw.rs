//! The drawing itself (feature `plot`): plotters on a bitmap backend.

use super::{err, PlotError, Series};
use crate::mission::attitude::AttitudeMap;
use crate::mission::cycle::TrajPoint;
use plotters::prelude::*;
use std::path::Path;

fn bounds(series: &[Series]) -> ((f64, f64), (f64, f64)) {
    let mut x = (f64::INFINITY, f64::NEG_INFINITY);
    let mut y = (f64::INFINITY, f64::NEG_INFINITY);
    for s in series {
        for &(a, b) in &s.points {
            if a.is_finite() && b.is_finite() {
                x = (x.0.min(a), x.1.max(a));
                y = (y.0.min(b), y.1.max(b));
            }
        }
    }
    let pad = |r: (f64, f64), frac: f64| {
        if !r.0.is_finite() {
            return (0.0, 1.0);
        }
        let w = (r.1 - r.0).abs().max(1e-9);
        (r.0 - frac * w, r.1 + frac * w)
    };
    (pad(x, 0.0), pad(y, 0.06))
}

/// The viridis colour map (8 anchor colours, linear in between) at `v` in `[lo, hi]`.
fn viridis(v: f64, lo: f64, hi: f64) -> RGBColor {
    const C: [(f64, f64, f64); 8] = [
        (68.0, 1.0, 84.0),
        (70.0, 50.0, 127.0),
        (54.0, 92.0, 141.0),
        (39.0, 127.0, 143.0),
        (31.0, 162.0, 136.0),
        (74.0, 194.0, 110.0),
        (160.0, 219.0, 57.0),
        (254.0, 232.0, 37.0),
    ];
    let t = if hi > lo && v.is_finite() {
        ((v - lo) / (hi - lo)).clamp(0.0, 1.0)
    } else {
        0.0
    };
    let x = t * (C.len() - 1) as f64;
    let i = (x.floor() as usize).min(C.len() - 2);
    let w = x - i as f64;
    let mix = |a: f64, b: f64| (a + (b - a) * w).round().clamp(0.0, 255.0) as u8;
    RGBColor(
        mix(C[i].0, C[i + 1].0),
        mix(C[i].1, C[i + 1].1),
        mix(C[i].2, C[i + 1].2),
    )
}

const PALETTE: [RGBColor; 8] = [
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(255, 127, 14),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(23, 190, 207),
];

/// A line chart of several series.
pub fn lines(
    path: &Path,
    title: &str,
    x_label: &str,
    y_label: &str,
    series: &[Series],
) -> Result<(), PlotError> {
    let root = BitMapBackend::new(path, (1000, 640)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(path, e))?;
    let ((x0, x1), (y0, y1)) = bounds(series);
    let mut chart = ChartBuilder::on(&root)
        .caption(title, ("sans-serif", 24))
        .margin(14)
        .x_label_area_size(44)
        .y_label_area_size(70)
        .build_cartesian_2d(x0..x1, y0..y1)
        .map_err(|e| err(path, e))?;
    chart
        .configure_mesh()
        .x_desc(x_label)
        .y_desc(y_label)
        .label_style(("sans-serif", 16))
        .draw()
        .map_err(|e| err(path, e))?;
    for (i, s) in series.iter().enumerate() {
        let c = PALETTE[i % PALETTE.len()];
        chart
            .draw_series(LineSeries::new(
                s.points
                    .iter()
                    .copied()
                    .filter(|p| p.0.is_finite() && p.1.is_finite()),
                c.stroke_width(2),
            ))
            .map_err(|e| err(path, e))?
            .label(s.label.clone())
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], c.stroke_width(2)));
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .label_font(("sans-serif", 15))
        .draw()
        .map_err(|e| err(path, e))?;
    root.present().map_err(|e| err(path, e))
}

/// A heat map of an attitude map (`psi` across, `gamma` up), with the maximum marked.
pub fn heatmap(path: &Path, title: &str, m: &AttitudeMap) -> Result<(), PlotError> {
    let root = BitMapBackend::new(path, (1000, 620)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(path, e))?;
    let (main, bar) = root.split_horizontally(880);
    let (p0, p1) = (
        m.psi_deg.first().copied().unwrap_or(-180.0),
        m.psi_deg.last().copied().unwrap_or(180.0),
    );
    let (g0, g1) = (
        m.gamma_deg.first().copied().unwrap_or(-90.0),
        m.gamma_deg.last().copied().unwrap_or(90.0),
    );
    let (lo, hi) = m
        .values_w
        .iter()
        .flatten()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &v| {
            (a.min(v), b.max(v))
        });
    let hi = if hi > lo { hi } else { lo + 1.0 };
    let mut chart = ChartBuilder::on(&main)
        .caption(title, ("sans-serif", 22))
        .margin(12)
        .x_label_area_size(44)
        .y_label_area_size(56)
        .build_cartesian_2d(p0..p1, g0..g1)
        .map_err(|e| err(path, e))?;
    chart
        .configure_mesh()
        .disable_mesh()
        .x_desc("heading psi (deg, from +y toward +x = downwind)")
        .y_desc("flight-path angle gamma (deg)")
        .label_style(("sans-serif", 15))
        .draw()
        .map_err(|e| err(path, e))?;
    let dp = if m.psi_deg.len() > 1 {
        (p1 - p0) / (m.psi_deg.len() - 1) as f64
    } else {
        1.0
    };
    let dg = if m.gamma_deg.len() > 1 {
        (g1 - g0) / (m.gamma_deg.len() - 1) as f64
    } else {
        1.0
    };
    let cells = m.gamma_deg.iter().enumerate().flat_map(|(i, &g)| {
        m.psi_deg
            .iter()
            .enumerate()
            .map(move |(j, &p)| (i, j, p, g))
    });
    chart
        .draw_series(cells.map(|(i, j, p, g)| {
            let v = m.values_w[i][j];
            let c = viridis(v, lo, hi);
            Rectangle::new(
                [
                    ((p - dp / 2.0).max(p0), (g - dg / 2.0).max(g0)),
                    ((p + dp / 2.0).min(p1), (g + dg / 2.0).min(g1)),
                ],
                c.filled(),
            )
        }))
        .map_err(|e| err(path, e))?;
    chart
        .draw_series(std::iter::once(Cross::new(
            (m.max.psi_deg, m.max.gamma_deg),
            8,
            RED.stroke_width(3),
        )))
        .map_err(|e| err(path, e))?
        .label(format!(
            "max {:.1} W at psi {:.1}, gamma {:.1} deg",
            m.max.value_w, m.max.psi_deg, m.max.gamma_deg
        ))
        .legend(|(x, y)| Cross::new((x + 10, y), 6, RED.stroke_width(3)));
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .label_font(("sans-serif", 15))
        .draw()
        .map_err(|e| err(path, e))?;
    // Colour bar.
    let mut cb = ChartBuilder::on(&bar)
        .margin_top(50)
        .margin_bottom(56)
        .margin_right(8)
        .y_label_area_size(60)
        .caption("W", ("sans-serif", 16))
        .build_cartesian_2d(0.0..1.0, lo..hi)
        .map_err(|e| err(path, e))?;
    cb.configure_mesh()
        .disable_mesh()
        .disable_x_axis()
        .label_style(("sans-serif", 13))
        .draw()
        .map_err(|e| err(path, e))?;
    let n = 100;
    cb.draw_series((0..n).map(|k| {
        let a = lo + (hi - lo) * k as f64 / n as f64;
        let b = lo + (hi - lo) * (k + 1) as f64 / n as f64;
        Rectangle::new(
            [(0.0, a), (1.0, b)],
            viridis(0.5 * (a + b), lo, hi).filled(),
        )
    }))
    .map_err(|e| err(path, e))?;
    root.present().map_err(|e| err(path, e))
}

/// 3-D cycle trajectories (wind-aligned frame), one per labelled cycle (Fig. 18).
pub fn trajectories(
    path: &Path,
    title: &str,
    cycles: &[(String, Vec<TrajPoint>)],
) -> Result<(), PlotError> {
    let root = BitMapBackend::new(path, (1000, 800)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(path, e))?;
    let all = cycles.iter().flat_map(|(_, t)| t.iter());
    let (mut xr, mut yr, mut hr) = (
        (f64::INFINITY, f64::NEG_INFINITY),
        (f64::INFINITY, f64::NEG_INFINITY),
        (0.0f64, f64::NEG_INFINITY),
    );
    for p in all {
        xr = (xr.0.min(p.x_m), xr.1.max(p.x_m));
        yr = (yr.0.min(p.y_m), yr.1.max(p.y_m));
        hr = (hr.0.min(p.h_m), hr.1.max(p.h_m));
    }
    if !xr.0.is_finite() {
        xr = (0.0, 1.0);
        yr = (0.0, 1.0);
        hr = (0.0, 1.0);
    }
    let mut chart = ChartBuilder::on(&root)
        .caption(title, ("sans-serif", 22))
        .margin(20)
        .build_cartesian_3d(
            xr.0..xr.1.max(xr.0 + 1.0),
            hr.0..hr.1.max(hr.0 + 1.0),
            yr.0..yr.1.max(yr.0 + 1.0),
        )
        .map_err(|e| err(path, e))?;
    chart.with_projection(|mut pb| {
        pb.yaw = 0.6;
        pb.pitch = 0.35;
        pb.scale = 0.85;
        pb.into_matrix()
    });
    chart
        .configure_axes()
        .light_grid_style(BLACK.mix(0.12))
        .max_light_lines(3)
        .label_style(("sans-serif", 13))
        .draw()
        .map_err(|e| err(path, e))?;
    for (i, (label, t)) in cycles.iter().enumerate() {
        let c = PALETTE[i % PALETTE.len()];
        chart
            .draw_series(LineSeries::new(
                t.iter().map(|p| (p.x_m, p.h_m, p.y_m)),
                c.stroke_width(2),
            ))
            .map_err(|e| err(path, e))?
            .label(label.clone())
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], c.stroke_width(2)));
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .label_font(("sans-serif", 15))
        .draw()
        .map_err(|e| err(path, e))?;
    root.present().map_err(|e| err(path, e))
}
