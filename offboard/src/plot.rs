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

const FONT: &str = "sans-serif";

fn register_font() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        // The embedded font is valid; a failure here would only lose the labels.
        let _ = plotters::style::register_font(FONT, FontStyle::Normal, dejavu::sans::regular());
    });
}

fn err<E: std::fmt::Display>(e: E) -> Error {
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

fn range(series: &[Series]) -> (f64, f64) {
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

fn panel<DB: DrawingBackend>(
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
fn lines<'a, DB: DrawingBackend + 'a>(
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

const BLUE: RGBColor = RGBColor(31, 119, 180);
const RED: RGBColor = RGBColor(214, 39, 40);
const GREEN: RGBColor = RGBColor(44, 160, 44);

/// Fig. 3: the eight time panels on the left, the x-y trajectory on the right.
fn draw<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    title: &str,
    samples: &[Sample],
) -> Result<(), Error> {
    root.fill(&WHITE).map_err(err)?;
    let root = root.titled(title, (FONT, 22)).map_err(err)?;
    let (left, right) = root.split_horizontally(1000);
    time_panels(&left, samples)?;
    trajectory_panel(&right, samples)
}

/// Attitude and command (deg), position error, thrust and the three torques against time.
fn time_panels<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    samples: &[Sample],
) -> Result<(), Error> {
    let cells = area.split_evenly((4, 2));
    let t_end = samples.last().map(|s| s.t).unwrap_or(1.0).max(1e-3);
    let deg = |f: &dyn Fn(&Sample) -> f64| {
        samples
            .iter()
            .map(|s| (s.t, f(s).to_degrees()))
            .collect::<Vec<_>>()
    };
    let val = |f: &dyn Fn(&Sample) -> f64| samples.iter().map(|s| (s.t, f(s))).collect::<Vec<_>>();
    let angle = |name: &'static str, i: usize| -> Vec<Series> {
        vec![
            (name, BLUE, deg(&|s| s.euler[i])),
            ("command", RED, deg(&|s| s.euler_command[i])),
        ]
    };
    let error = |s: &Sample| (s.position_command - s.position).norm();
    panel(&cells[0], "roll phi", "[deg]", t_end, angle("phi", 0))?;
    panel(&cells[2], "pitch theta", "[deg]", t_end, angle("theta", 1))?;
    panel(&cells[4], "yaw psi", "[deg]", t_end, angle("psi", 2))?;
    let e = vec![("|e|", GREEN, val(&error))];
    panel(&cells[6], "position error |p_c - p|", "[m]", t_end, e)?;
    let one = |name, f: &dyn Fn(&Sample) -> f64| vec![(name, BLUE, val(f))];
    panel(&cells[1], "thrust T", "[N]", t_end, one("T", &|s| s.thrust))?;
    let torque = |name, i: usize| one(name, &move |s: &Sample| s.torque[i]);
    panel(
        &cells[3],
        "roll torque tau_1",
        "[N m]",
        t_end,
        torque("tau_1", 0),
    )?;
    panel(
        &cells[5],
        "pitch torque tau_2",
        "[N m]",
        t_end,
        torque("tau_2", 1),
    )?;
    panel(
        &cells[7],
        "yaw torque tau_3",
        "[N m]",
        t_end,
        torque("tau_3", 2),
    )
}

/// Centre and side (m) of a square that holds the flown and commanded x-y paths, 10 % margin.
fn xy_square(samples: &[Sample]) -> (f64, f64, f64) {
    let (mut x0, mut x1, mut y0, mut y1) = (
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::INFINITY,
        f64::NEG_INFINITY,
    );
    for p in samples
        .iter()
        .flat_map(|s| [s.position, s.position_command])
    {
        if p.x.is_finite() {
            x0 = x0.min(p.x);
            x1 = x1.max(p.x);
        }
        if p.y.is_finite() {
            y0 = y0.min(p.y);
            y1 = y1.max(p.y);
        }
    }
    if !x0.is_finite() || !y0.is_finite() {
        (x0, x1, y0, y1) = (-1.0, 1.0, -1.0, 1.0);
    }
    let span = (x1 - x0).max(y1 - y0).max(1.0) * 1.1;
    ((x0 + x1) / 2.0, (y0 + y1) / 2.0, span)
}

/// The x-y trajectory over the command, equal scales.
fn trajectory_panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    samples: &[Sample],
) -> Result<(), Error> {
    let (cx, cy, span) = xy_square(samples);
    let mut chart = ChartBuilder::on(area)
        .caption("trajectory (ENU, m)", (FONT, 16))
        .margin(12)
        .x_label_area_size(30)
        .y_label_area_size(40)
        .build_cartesian_2d(
            cx - span / 2.0..cx + span / 2.0,
            cy - span / 2.0..cy + span / 2.0,
        )
        .map_err(err)?;
    chart
        .configure_mesh()
        .x_desc("x east [m]")
        .y_desc("y north [m]")
        .label_style((FONT, 11))
        .draw()
        .map_err(err)?;
    let flown: Series = (
        "flown",
        BLUE,
        samples
            .iter()
            .map(|s| (s.position.x, s.position.y))
            .collect(),
    );
    let command: Series = (
        "command",
        RED,
        samples
            .iter()
            .map(|s| (s.position_command.x, s.position_command.y))
            .collect(),
    );
    lines(&mut chart, vec![(flown, 2), (command, 1)], 12)
}
