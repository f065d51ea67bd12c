//! The paper's Fig. 3 for a run, as PNG and SVG: Euler angles and their commands, the control
//! inputs (T and the three torques), and the x-y trajectory over the commanded rectangle.
//!
//! Text is rendered with the DejaVu Sans font embedded by the `dejavu` crate, so a fresh machine
//! with no system fonts draws the same picture.

use crate::report::Sample;
use crate::Error;
use plotters::coord::types::RangedCoordf64;
use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::{Path, PathBuf};
use std::sync::Once;

mod fig3;
mod sweep;

use fig3::draw;
pub use sweep::{sweep_curves, sweep_heatmap};

pub(super) const FONT: &str = "sans-serif";

pub(super) fn register_font() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        // The embedded font is valid; a failure here would only lose the labels.
        let _ = plotters::style::register_font(FONT, FontStyle::Normal, dejavu::sans::regular());
    });
}

pub(super) fn err<E: std::fmt::Display>(e: E) -> Error {
    Error::Report(e.to_string())
}

/// Draws Fig. 3 for `samples` into `dir/<stem>.png` and `dir/<stem>.svg`; returns both paths.
pub fn fig3(
    dir: &Path,
    stem: &str,
    title: &str,
    samples: &[Sample],
) -> Result<(PathBuf, PathBuf), Error> {
    register_font();
    std::fs::create_dir_all(dir).map_err(|e| Error::Report(format!("{}: {e}", dir.display())))?;
    let png = dir.join(format!("{stem}.png"));
    let svg = dir.join(format!("{stem}.svg"));
    let size = (1500, 1000);
    {
        let root = BitMapBackend::new(&png, size).into_drawing_area();
        draw(&root, title, samples)?;
        root.present().map_err(err)?;
    }
    {
        let root = SVGBackend::new(&svg, size).into_drawing_area();
        draw(&root, title, samples)?;
        root.present().map_err(err)?;
    }
    Ok((png, svg))
}

type Series<'a> = (&'a str, RGBColor, Vec<(f64, f64)>);

pub(super) fn range(series: &[Series]) -> (f64, f64) {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for (_, _, pts) in series {
        for &(_, y) in pts {
            if y.is_finite() {
                lo = lo.min(y);
                hi = hi.max(y);
            }
        }
    }
    if !lo.is_finite() {
        return (-1.0, 1.0);
    }
    let pad = ((hi - lo) * 0.08).max(1e-6 * (1.0 + hi.abs()));
    (lo - pad, hi + pad)
}

pub(super) fn panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    caption: &str,
    y_label: &str,
    t_end: f64,
    series: Vec<Series>,
) -> Result<(), Error> {
    let (lo, hi) = range(&series);
    let mut chart = ChartBuilder::on(area)
        .caption(caption, (FONT, 16))
        .margin(6)
        .x_label_area_size(30)
        .y_label_area_size(64)
        .build_cartesian_2d(0.0..t_end, lo..hi)
        .map_err(err)?;
    chart
        .configure_mesh()
        .x_desc("t [s]")
        .y_desc(y_label)
        .label_style((FONT, 11))
        .light_line_style(WHITE.mix(0.0))
        .draw()
        .map_err(err)?;
    let widths = series.into_iter().map(|s| (s, 2)).collect();
    lines(&mut chart, widths, 11)
}

/// A chart with metres or seconds on both axes.
type Chart<'a, DB> = ChartContext<'a, DB, Cartesian2d<RangedCoordf64, RangedCoordf64>>;

/// Draws each series with its line width (px), then the legend in `font` pt.
pub(super) fn lines<'a, DB: DrawingBackend + 'a>(
    chart: &mut Chart<'a, DB>,
    series: Vec<(Series, u32)>,
    font: u32,
) -> Result<(), Error> {
    for ((name, color, pts), width) in series {
        chart
            .draw_series(LineSeries::new(pts, color.stroke_width(width)))
            .map_err(err)?
            .label(name)
            .legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 16, y)], color.stroke_width(width))
            });
    }
    chart
        .configure_series_labels()
        .label_font((FONT, font))
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK.mix(0.3))
        .draw()
        .map_err(err)?;
    Ok(())
}

pub(super) const BLUE: RGBColor = RGBColor(31, 119, 180);
pub(super) const RED: RGBColor = RGBColor(214, 39, 40);
pub(super) const GREEN: RGBColor = RGBColor(44, 160, 44);

/// One axis of a sweep plot: linear, or log10 (drawn as log10 of the value on a linear axis,
/// labelled with the values) when every value is positive and they span at least 20x.
#[derive(Debug, Clone, Copy)]
pub(super) struct Scale {
    log: bool,
    lo: f64,
    hi: f64,
}

impl Scale {
    fn fit(values: impl Iterator<Item = f64>) -> Self {
        let v: Vec<f64> = values.filter(|x| x.is_finite()).collect();
        let (lo, hi) = v
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), x| {
                (a.min(*x), b.max(*x))
            });
        if !lo.is_finite() {
            return Scale {
                log: false,
                lo: 0.0,
                hi: 1.0,
            };
        }
        let log = lo > 0.0 && hi / lo >= 20.0;
        let (a, b) = if log {
            (lo.log10(), hi.log10())
        } else {
            (lo, hi)
        };
        let pad = ((b - a) * 0.08).max(1e-9 * (1.0 + b.abs()));
        Scale {
            log,
            lo: a - pad,
            hi: b + pad,
        }
    }
    fn map(&self, x: f64) -> f64 {
        if self.log {
            x.log10()
        } else {
            x
        }
    }
    fn label(&self, v: f64) -> String {
        let x = if self.log { 10f64.powf(v) } else { v };
        if x != 0.0 && (x.abs() < 1e-2 || x.abs() >= 1e4) {
            format!("{x:.1e}")
        } else {
            format!("{x:.3}")
                .trim_end_matches('0')
                .trim_end_matches('.')
                .to_string()
        }
    }
}

/// A point of a one-key sweep: the key's value and the case's figures.
pub type SweepPoint<'a> = (f64, &'a crate::report::Figures);
