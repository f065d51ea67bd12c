//! Fig. 3 panels: the Euler angles and their commands, the control inputs, the x-y path over
//! the commanded one.

use super::*;

/// Fig. 3: the eight time panels on the left, the x-y trajectory on the right.
pub(super) fn draw<DB: DrawingBackend>(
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
pub(super) fn time_panels<DB: DrawingBackend>(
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
pub(super) fn xy_square(samples: &[Sample]) -> (f64, f64, f64) {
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
pub(super) fn trajectory_panel<DB: DrawingBackend>(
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
