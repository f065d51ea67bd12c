//! The paper's Fig. 3 for a run, as PNG and SVG: Euler angles and their commands, the control
//! inputs (T and the three torques), and the x-y trajectory over the commanded rectangle.
//!
//! Text is rendered with the DejaVu Sans font embedded by the `dejavu` crate, so a fresh machine
//! with no system fonts draws the same picture.

use crate::report::Sample;
use crate::Error;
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
    for (name, color, pts) in series {
        chart
            .draw_series(LineSeries::new(pts, color.stroke_width(2)))
            .map_err(err)?
            .label(name)
            .legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 16, y)], color.stroke_width(2))
            });
    }
    chart
        .configure_series_labels()
        .label_font((FONT, 11))
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK.mix(0.3))
        .draw()
        .map_err(err)?;
    Ok(())
}

fn draw<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    title: &str,
    samples: &[Sample],
) -> Result<(), Error> {
    root.fill(&WHITE).map_err(err)?;
    let root = root.titled(title, (FONT, 22)).map_err(err)?;
    let (left, right) = root.split_horizontally(1000);
    let cells = left.split_evenly((4, 2));
    let t_end = samples.last().map(|s| s.t).unwrap_or(1.0).max(1e-3);
    let deg = |f: &dyn Fn(&Sample) -> f64| {
        samples
            .iter()
            .map(|s| (s.t, f(s).to_degrees()))
            .collect::<Vec<_>>()
    };
    let val = |f: &dyn Fn(&Sample) -> f64| samples.iter().map(|s| (s.t, f(s))).collect::<Vec<_>>();
    let blue = RGBColor(31, 119, 180);
    let red = RGBColor(214, 39, 40);
    let green = RGBColor(44, 160, 44);

    let angle = |name: &'static str, i: usize| -> Vec<Series> {
        vec![
            (name, blue, deg(&|s| s.euler[i])),
            ("command", red, deg(&|s| s.euler_command[i])),
        ]
    };
    panel(&cells[0], "roll phi", "[deg]", t_end, angle("phi", 0))?;
    panel(&cells[2], "pitch theta", "[deg]", t_end, angle("theta", 1))?;
    panel(&cells[4], "yaw psi", "[deg]", t_end, angle("psi", 2))?;
    panel(
        &cells[6],
        "position error |p_c - p|",
        "[m]",
        t_end,
        vec![(
            "|e|",
            green,
            val(&|s| (s.position_command - s.position).norm()),
        )],
    )?;
    panel(
        &cells[1],
        "thrust T",
        "[N]",
        t_end,
        vec![("T", blue, val(&|s| s.thrust))],
    )?;
    panel(
        &cells[3],
        "roll torque tau_1",
        "[N m]",
        t_end,
        vec![("tau_1", blue, val(&|s| s.torque.x))],
    )?;
    panel(
        &cells[5],
        "pitch torque tau_2",
        "[N m]",
        t_end,
        vec![("tau_2", blue, val(&|s| s.torque.y))],
    )?;
    panel(
        &cells[7],
        "yaw torque tau_3",
        "[N m]",
        t_end,
        vec![("tau_3", blue, val(&|s| s.torque.z))],
    )?;

    // x-y trajectory over the command, equal scales.
    let xs = samples
        .iter()
        .flat_map(|s| [s.position.x, s.position_command.x]);
    let ys = samples
        .iter()
        .flat_map(|s| [s.position.y, s.position_command.y]);
    let (mut x0, mut x1, mut y0, mut y1) = (
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::INFINITY,
        f64::NEG_INFINITY,
    );
    for x in xs.filter(|v| v.is_finite()) {
        x0 = x0.min(x);
        x1 = x1.max(x);
    }
    for y in ys.filter(|v| v.is_finite()) {
        y0 = y0.min(y);
        y1 = y1.max(y);
    }
    if !x0.is_finite() || !y0.is_finite() {
        (x0, x1, y0, y1) = (-1.0, 1.0, -1.0, 1.0);
    }
    let span = (x1 - x0).max(y1 - y0).max(1.0) * 1.1;
    let (cx, cy) = ((x0 + x1) / 2.0, (y0 + y1) / 2.0);
    let mut chart = ChartBuilder::on(&right)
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
    chart
        .draw_series(LineSeries::new(
            samples.iter().map(|s| (s.position.x, s.position.y)),
            blue.stroke_width(2),
        ))
        .map_err(err)?
        .label("flown")
        .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 16, y)], blue.stroke_width(2)));
    chart
        .draw_series(LineSeries::new(
            samples
                .iter()
                .map(|s| (s.position_command.x, s.position_command.y)),
            red.stroke_width(1),
        ))
        .map_err(err)?
        .label("command")
        .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 16, y)], red.stroke_width(1)));
    chart
        .configure_series_labels()
        .label_font((FONT, 12))
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK.mix(0.3))
        .draw()
        .map_err(err)?;
    Ok(())
}
