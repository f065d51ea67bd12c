//! Sweep figures: the figures against one varied key (curves), and a two-key grid as a heat
//! map with its stability boundary.

use super::*;

/// Draws into `dir/<stem>.png` and `dir/<stem>.svg` with the same drawing code.
macro_rules! png_and_svg {
    ($dir:expr, $stem:expr, $size:expr, |$root:ident| $draw:expr) => {{
        register_font();
        std::fs::create_dir_all($dir)
            .map_err(|e| Error::Report(format!("{}: {e}", $dir.display())))?;
        let png = $dir.join(format!("{}.png", $stem));
        let svg = $dir.join(format!("{}.svg", $stem));
        {
            let $root = BitMapBackend::new(&png, $size).into_drawing_area();
            $draw?;
            $root.present().map_err(err)?;
        }
        {
            let $root = SVGBackend::new(&svg, $size).into_drawing_area();
            $draw?;
            $root.present().map_err(err)?;
        }
        Ok((png, svg))
    }};
}

/// A one-key sweep: RMS position error, peak torque and torque energy against the key, stable
/// cases as blue dots joined by a line, diverged ones (figures up to divergence) as red crosses.
pub fn sweep_curves(
    dir: &Path,
    stem: &str,
    title: &str,
    key: &str,
    points: &[SweepPoint],
) -> Result<(PathBuf, PathBuf), Error> {
    png_and_svg!(dir, stem, (1500, 520), |root| draw_curves(
        &root, title, key, points
    ))
}

fn draw_curves<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    title: &str,
    key: &str,
    points: &[SweepPoint],
) -> Result<(), Error> {
    root.fill(&WHITE).map_err(err)?;
    let root = root.titled(title, (FONT, 20)).map_err(err)?;
    let cells = root.split_evenly((1, 3));
    let metrics: [Metric; 3] = [
        ("RMS position error", "[m]", |f| f.pos_rms_m),
        ("peak torque, max over axes", "[N m]", |f| {
            f.tau_peak_nm.iter().cloned().fold(0.0, f64::max)
        }),
        ("torque energy ∫|tau|² dt", "[N² m² s]", |f| {
            f.tau_energy
        }),
    ];
    let sx = Scale::fit(points.iter().map(|p| p.0));
    for (cell, metric) in cells.iter().zip(metrics) {
        draw_metric(cell, metric, key, &sx, points)?;
    }
    Ok(())
}

/// A figure of the sweep: its name, its unit, and how to read it from a point's figures.
type Metric = (
    &'static str,
    &'static str,
    fn(&crate::report::Figures) -> f64,
);

/// One metric over the swept key in `cell`: the stable points joined by a line, the diverged
/// ones as red crosses, on the axes `sx` (the key) and one fitted to the metric.
fn draw_metric<DB: DrawingBackend>(
    cell: &DrawingArea<DB, Shift>,
    (name, unit, metric): Metric,
    key: &str,
    sx: &Scale,
    points: &[SweepPoint],
) -> Result<(), Error> {
    let sy = Scale::fit(points.iter().map(|p| metric(p.1)));
    let mut chart = ChartBuilder::on(cell)
        .caption(name, (FONT, 15))
        .margin(10)
        .x_label_area_size(36)
        .y_label_area_size(70)
        .build_cartesian_2d(sx.lo..sx.hi, sy.lo..sy.hi)
        .map_err(err)?;
    let x_desc = format!("{key}{}", if sx.log { " (log)" } else { "" });
    let y_desc = format!("{unit}{}", if sy.log { " (log)" } else { "" });
    chart
        .configure_mesh()
        .x_desc(x_desc)
        .y_desc(y_desc)
        .x_label_formatter(&|v| sx.label(*v))
        .y_label_formatter(&|v| sy.label(*v))
        .label_style((FONT, 11))
        .draw()
        .map_err(err)?;
    let stable: Vec<(f64, f64)> = points
        .iter()
        .filter(|p| p.1.stable)
        .map(|p| (sx.map(p.0), sy.map(metric(p.1))))
        .collect();
    chart
        .draw_series(LineSeries::new(stable.clone(), BLUE.stroke_width(1)))
        .map_err(err)?;
    chart
        .draw_series(stable.iter().map(|&p| Circle::new(p, 4, BLUE.filled())))
        .map_err(err)?
        .label("stable")
        .legend(|(x, y)| Circle::new((x + 8, y), 4, BLUE.filled()));
    chart
        .draw_series(
            points
                .iter()
                .filter(|p| !p.1.stable)
                .map(|p| Cross::new((sx.map(p.0), sy.map(metric(p.1))), 6, RED.stroke_width(2))),
        )
        .map_err(err)?
        .label("diverged (figures up to divergence)")
        .legend(|(x, y)| Cross::new((x + 8, y), 5, RED.stroke_width(2)));
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperRight)
        .label_font((FONT, 11))
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK.mix(0.3))
        .draw()
        .map_err(err)?;
    Ok(())
}

/// The colour of `x` in `[0, 1]`: dark blue through green to yellow (viridis-like).
fn heat(x: f64) -> RGBColor {
    const STOPS: [(f64, f64, f64); 5] = [
        (68.0, 1.0, 84.0),
        (59.0, 82.0, 139.0),
        (33.0, 145.0, 140.0),
        (94.0, 201.0, 98.0),
        (253.0, 231.0, 37.0),
    ];
    let x = x.clamp(0.0, 1.0) * (STOPS.len() - 1) as f64;
    let i = (x.floor() as usize).min(STOPS.len() - 2);
    let f = x - i as f64;
    let (a, b) = (STOPS[i], STOPS[i + 1]);
    let mix = |p: f64, q: f64| (p + (q - p) * f).round() as u8;
    RGBColor(mix(a.0, b.0), mix(a.1, b.1), mix(a.2, b.2))
}

/// One axis of a two-key sweep: the key and its values (as printed).
pub type HeatAxis<'a> = (&'a str, &'a [String]);

/// A two-key sweep: a heat map of log10 RMS position error over the grid (`figures[j * nx + i]`
/// for x value `i`, y value `j`), diverged cells grey, the stability boundary drawn black.
pub fn sweep_heatmap(
    dir: &Path,
    stem: &str,
    title: &str,
    x: HeatAxis,
    y: HeatAxis,
    figures: &[&crate::report::Figures],
) -> Result<(PathBuf, PathBuf), Error> {
    png_and_svg!(dir, stem, (1100, 900), |root| draw_heatmap(
        &root, title, x, y, figures
    ))
}

fn draw_heatmap<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    title: &str,
    (kx, xs): HeatAxis,
    (ky, ys): HeatAxis,
    figures: &[&crate::report::Figures],
) -> Result<(), Error> {
    root.fill(&WHITE).map_err(err)?;
    let root = root.titled(title, (FONT, 20)).map_err(err)?;
    let (nx, ny) = (xs.len(), ys.len());
    let at = |i: usize, j: usize| figures[j * nx + i];
    let logs: Vec<f64> = figures
        .iter()
        .filter(|f| f.stable && f.pos_rms_m > 0.0)
        .map(|f| f.pos_rms_m.log10())
        .collect();
    let (lo, hi) = logs
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), x| {
            (a.min(*x), b.max(*x))
        });
    let (lo, hi) = if lo.is_finite() {
        (lo, hi.max(lo + 1e-9))
    } else {
        (0.0, 1.0)
    };
    let mut chart = ChartBuilder::on(&root)
        .caption(
            format!(
                "colour: log10 RMS position error, {:.3} m (dark) .. {:.3} m (yellow); grey: diverged",
                10f64.powf(lo),
                10f64.powf(hi)
            ),
            (FONT, 14),
        )
        .margin(16)
        .x_label_area_size(44)
        .y_label_area_size(80)
        .build_cartesian_2d(-0.5..nx as f64 - 0.5, -0.5..ny as f64 - 0.5)
        .map_err(err)?;
    let label = |values: &[String], v: f64| {
        let i = v.round();
        if (v - i).abs() < 1e-6 && i >= 0.0 && (i as usize) < values.len() {
            values[i as usize].clone()
        } else {
            String::new()
        }
    };
    chart
        .configure_mesh()
        .disable_mesh()
        .x_desc(kx)
        .y_desc(ky)
        .x_labels(nx.min(24))
        .y_labels(ny.min(24))
        .x_label_formatter(&|v| label(xs, *v))
        .y_label_formatter(&|v| label(ys, *v))
        .label_style((FONT, 12))
        .draw()
        .map_err(err)?;
    heat_cells(&mut chart, nx, ny, &at, (lo, hi))?;
    stability_boundary(&mut chart, nx, ny, &at)
}

/// The cells of the heat map: log10 RMS in colour for stable cases (with the value written on
/// small grids), grey for diverged ones.
fn heat_cells<'a, DB: DrawingBackend + 'a>(
    chart: &mut Chart<'a, DB>,
    nx: usize,
    ny: usize,
    at: &dyn Fn(usize, usize) -> &'a crate::report::Figures,
    (lo, hi): (f64, f64),
) -> Result<(), Error> {
    let cell = |i: usize, j: usize| {
        let (x, y) = (i as f64, j as f64);
        [(x - 0.5, y - 0.5), (x + 0.5, y + 0.5)]
    };
    for j in 0..ny {
        for i in 0..nx {
            let f = at(i, j);
            let shade = (f.pos_rms_m.max(1e-12).log10() - lo) / (hi - lo);
            let colour = if f.stable {
                heat(shade)
            } else {
                RGBColor(150, 150, 150)
            };
            chart
                .draw_series(std::iter::once(Rectangle::new(cell(i, j), colour.filled())))
                .map_err(err)?;
            if nx <= 14 && ny <= 14 {
                let text = if f.stable {
                    format!("{:.3}", f.pos_rms_m)
                } else {
                    format!("div {:.0}s", f.diverged_at_s.unwrap_or(0.0))
                };
                let style = TextStyle::from((FONT, 12).into_font())
                    .color(if f.stable && shade < 0.6 {
                        &WHITE
                    } else {
                        &BLACK
                    })
                    .pos(plotters::style::text_anchor::Pos::new(
                        plotters::style::text_anchor::HPos::Center,
                        plotters::style::text_anchor::VPos::Center,
                    ));
                chart
                    .draw_series(std::iter::once(Text::new(
                        text,
                        (i as f64, j as f64),
                        style,
                    )))
                    .map_err(err)?;
            }
        }
    }
    Ok(())
}

/// The stability boundary: an edge between a stable and a diverged neighbour, drawn black.
fn stability_boundary<'a, DB: DrawingBackend + 'a>(
    chart: &mut Chart<'a, DB>,
    nx: usize,
    ny: usize,
    at: &dyn Fn(usize, usize) -> &'a crate::report::Figures,
) -> Result<(), Error> {
    // The stability boundary: an edge between a stable and a diverged neighbour.
    let mut edges = Vec::new();
    for j in 0..ny {
        for i in 0..nx {
            let (x, y) = (i as f64, j as f64);
            if i + 1 < nx && at(i, j).stable != at(i + 1, j).stable {
                edges.push(vec![(x + 0.5, y - 0.5), (x + 0.5, y + 0.5)]);
            }
            if j + 1 < ny && at(i, j).stable != at(i, j + 1).stable {
                edges.push(vec![(x - 0.5, y + 0.5), (x + 0.5, y + 0.5)]);
            }
        }
    }
    chart
        .draw_series(
            edges
                .into_iter()
                .map(|e| PathElement::new(e, BLACK.stroke_width(4))),
        )
        .map_err(err)?;
    Ok(())
}
