//! Figures of a run (the keys of `reproduce --json` and `fly --json`), and its CSV time series.

use crate::trajectory::Trajectory;
use nalgebra::{Vector3, Vector4};
use serde::{Deserialize, Serialize};
use std::io::Write;
use std::path::Path;

/// One control sample of a run, in the paper's frames.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sample {
    /// Time from the trajectory's start, s.
    pub t: f64,
    /// `p`, m, ENU.
    pub position: Vector3<f64>,
    /// `p_c`, m, ENU.
    pub position_command: Vector3<f64>,
    /// `(phi, theta, psi)`, rad.
    pub euler: Vector3<f64>,
    /// `(phi_c, theta_c, psi_c)`, rad.
    pub euler_command: Vector3<f64>,
    /// `T`, N.
    pub thrust: f64,
    /// `tau_a`, N m, FLU.
    pub torque: Vector3<f64>,
    /// Commanded rotor speeds, rad/s.
    pub rotor_speeds: Vector4<f64>,
    /// Angle between body z and world z, rad.
    pub tilt: f64,
}

impl Sample {
    /// A sample of the controller's command at `t` for `state` and reference `r`.
    pub fn of(
        t: f64,
        state: &protocol::VehicleState,
        r: &crate::trajectory::Reference,
        cmd: &crate::controller::Output,
    ) -> Self {
        Sample {
            t,
            position: state.position,
            position_command: r.position,
            euler: state.euler(),
            euler_command: cmd.euler_command,
            thrust: cmd.thrust,
            torque: cmd.torque,
            rotor_speeds: cmd.rotor_speeds,
            tilt: state.tilt(),
        }
    }
}

/// The keys of [`Figures`] in `--json`, as the README documents them.
pub const FIGURE_KEYS: [&str; 12] = [
    "name",
    "stable",
    "diverged_at_s",
    "diverging_from_s",
    "pos_rms_m",
    "pos_max_m",
    "overshoot_m",
    "tau_peak_nm",
    "tau_energy",
    "thrust_peak_n",
    "tilt_max_deg",
    "rotor_max_rad_s",
];

/// Position error past which a run is reported as leaving the track (the figure
/// `diverging_from_s`; nothing is stopped), m. The flight itself is stopped only at
/// [`crate::controller::ABORT_POSITION_ERROR`].
pub const DIVERGING_FROM_ERROR: f64 = 10.0;

/// The figures of one run, as `--json` prints them.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Figures {
    /// Case or run name.
    pub name: String,
    /// No divergence over the whole duration.
    pub stable: bool,
    /// Time of divergence (the rule of [`crate::controller::divergence`]), s, or `null`.
    pub diverged_at_s: Option<f64>,
    /// The first time the position error exceeded [`DIVERGING_FROM_ERROR`], s, or `null`:
    /// when a run that diverges left the track (the divergence itself comes later).
    pub diverging_from_s: Option<f64>,
    /// RMS of `|p_c - p|`, m.
    pub pos_rms_m: f64,
    /// Largest `|p_c - p|`, m.
    pub pos_max_m: f64,
    /// Largest excursion past a corner, as the trajectory defines it
    /// ([`Trajectory::overshoot`]; the rectangle: `x - 20` after t = 20 s, `y - 20` after
    /// t = 40 s), m, or `null` for a trajectory without corners.
    pub overshoot_m: Option<f64>,
    /// Largest `|tau_i|`, [roll, pitch, yaw], N m.
    pub tau_peak_nm: [f64; 3],
    /// `integral |tau|^2 dt`, N^2 m^2 s.
    pub tau_energy: f64,
    /// Largest `T`, N.
    pub thrust_peak_n: f64,
    /// Largest tilt, deg.
    pub tilt_max_deg: f64,
    /// Largest commanded rotor speed, rad/s.
    pub rotor_max_rad_s: f64,
}

impl Figures {
    /// Figures of a run sampled every `dt` s while flying `trajectory` (the one flown, with
    /// its offset: it says what overshooting means).
    pub fn compute(
        name: &str,
        samples: &[Sample],
        dt: f64,
        diverged_at_s: Option<f64>,
        trajectory: &dyn Trajectory,
    ) -> Self {
        let mut sq = 0.0;
        let mut pos_max: f64 = 0.0;
        let mut overshoot: Option<f64> = None;
        let mut tau_peak = [0.0f64; 3];
        let mut energy = 0.0;
        let mut thrust_peak: f64 = 0.0;
        let mut tilt_max: f64 = 0.0;
        let mut rotor_max: f64 = 0.0;
        let mut diverging_from = None;
        for s in samples {
            let e = (s.position_command - s.position).norm();
            if e > DIVERGING_FROM_ERROR && diverging_from.is_none() {
                diverging_from = Some(s.t);
            }
            sq += e * e;
            pos_max = pos_max.max(e);
            if let Some(o) = trajectory.overshoot(s.t, &s.position) {
                overshoot = Some(overshoot.map_or(o, |m: f64| m.max(o)));
            }
            for (peak, tau) in tau_peak.iter_mut().zip(s.torque.iter()) {
                *peak = peak.max(tau.abs());
            }
            energy += s.torque.norm_squared() * dt;
            thrust_peak = thrust_peak.max(s.thrust);
            tilt_max = tilt_max.max(s.tilt);
            rotor_max = rotor_max.max(s.rotor_speeds.max());
        }
        let n = samples.len().max(1) as f64;
        Figures {
            name: name.to_string(),
            stable: diverged_at_s.is_none(),
            diverged_at_s,
            diverging_from_s: diverging_from,
            pos_rms_m: (sq / n).sqrt(),
            pos_max_m: pos_max,
            overshoot_m: overshoot.map(|o| o.max(0.0)),
            tau_peak_nm: tau_peak,
            tau_energy: energy,
            thrust_peak_n: thrust_peak,
            tilt_max_deg: tilt_max.to_degrees(),
            rotor_max_rad_s: rotor_max,
        }
    }
}

/// `reproduce --json`: `{"cases": [figures, ...]}`.
#[derive(Debug, Clone, Serialize)]
pub struct Cases<'a> {
    /// One per case, in the order run.
    pub cases: &'a [Figures],
}

/// Exactly one JSON object on one line, keys sorted (the order `--json` has always printed).
pub fn to_json(value: &impl Serialize) -> serde_json::Result<String> {
    // Through `Value`: its map is ordered by key, so nested and flattened structs print alike.
    serde_json::to_string(&serde_json::to_value(value)?)
}

/// Prints figures as an aligned table for people.
pub fn table(figures: &[Figures]) -> String {
    let mut out = String::new();
    out.push_str(&format!(
        "{:<28} {:>8} {:>9} {:>9} {:>9} {:>26} {:>9} {:>8} {:>8} {:>8}\n",
        "case",
        "stable",
        "rms [m]",
        "max [m]",
        "over [m]",
        "tau peak r/p/y [N m]",
        "tau^2 dt",
        "T pk [N]",
        "tilt [°]",
        "w [r/s]"
    ));
    for f in figures {
        let stable = match f.diverged_at_s {
            None => "yes".to_string(),
            Some(t) => format!("no@{t:.2}s"),
        };
        out.push_str(&format!(
            "{:<28} {:>8} {:>9.4} {:>9.4} {:>9} {:>26} {:>9.3e} {:>8.3} {:>8.2} {:>8.1}\n",
            f.name,
            stable,
            f.pos_rms_m,
            f.pos_max_m,
            f.overshoot_m
                .map_or_else(|| "-".to_string(), |o| format!("{o:.4}")),
            format!(
                "{:.2e}/{:.2e}/{:.2e}",
                f.tau_peak_nm[0], f.tau_peak_nm[1], f.tau_peak_nm[2]
            ),
            f.tau_energy,
            f.thrust_peak_n,
            f.tilt_max_deg,
            f.rotor_max_rad_s
        ));
    }
    out
}

/// Writes the time series of a run as CSV (SI units, ENU/FLU, angles in rad).
pub fn write_csv(path: &Path, samples: &[Sample]) -> std::io::Result<()> {
    let mut w = std::io::BufWriter::new(std::fs::File::create(path)?);
    writeln!(
        w,
        "t_s,x_m,y_m,z_m,x_c_m,y_c_m,z_c_m,phi_rad,theta_rad,psi_rad,phi_c_rad,theta_c_rad,psi_c_rad,\
         thrust_n,tau_roll_nm,tau_pitch_nm,tau_yaw_nm,w1_rad_s,w2_rad_s,w3_rad_s,w4_rad_s"
    )?;
    for s in samples {
        let p = &s.position;
        let c = &s.position_command;
        let e = &s.euler;
        let ec = &s.euler_command;
        let tq = &s.torque;
        let r = &s.rotor_speeds;
        writeln!(
            w,
            "{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{}",
            s.t,
            p.x,
            p.y,
            p.z,
            c.x,
            c.y,
            c.z,
            e.x,
            e.y,
            e.z,
            ec.x,
            ec.y,
            ec.z,
            s.thrust,
            tq.x,
            tq.y,
            tq.z,
            r[0],
            r[1],
            r[2],
            r[3]
        )?;
    }
    w.flush()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample(t: f64, x: f64, y: f64, xc: f64, yc: f64) -> Sample {
        Sample {
            t,
            position: Vector3::new(x, y, 0.0),
            position_command: Vector3::new(xc, yc, 0.0),
            euler: Vector3::zeros(),
            euler_command: Vector3::zeros(),
            thrust: 4.0,
            torque: Vector3::new(0.1, -0.2, 0.0),
            rotor_speeds: Vector4::repeat(600.0),
            tilt: 0.1,
        }
    }

    #[test]
    fn overshoot_is_null_where_the_trajectory_has_no_corners() {
        let s = [sample(25.0, 20.5, 5.0, 20.0, 5.0)];
        let hover = crate::trajectory::Hover {
            position: Vector3::new(20.0, 5.0, 2.0),
            yaw: 0.0,
            duration: 30.0,
        };
        let f = Figures::compute("hover", &s, 0.5, None, &hover);
        assert_eq!(f.overshoot_m, None);
        assert!(to_json(&f).unwrap().contains(r#""overshoot_m":null"#));
        assert!(table(&[f]).lines().nth(1).unwrap().contains(" - "));
        // The same samples against the rectangle shifted 1 m east: 0.5 m short of overshooting
        // its first corner becomes 0 (never negative).
        let shifted = crate::trajectory::Shifted {
            inner: crate::trajectory::Rectangle { altitude: 0.0 },
            offset: Vector3::new(1.0, 0.0, 0.0),
        };
        let g = Figures::compute("r", &s, 0.5, None, &shifted);
        assert_eq!(g.overshoot_m, Some(0.0));
    }

    #[test]
    fn figures_of_a_known_series() {
        let s = [
            sample(10.0, 9.0, 0.0, 10.0, 0.0),
            sample(25.0, 20.5, 5.0, 20.0, 5.0),
            sample(45.0, 15.0, 20.2, 15.0, 20.0),
        ];
        let f = Figures::compute(
            "x",
            &s,
            0.5,
            None,
            &crate::trajectory::Rectangle { altitude: 0.0 },
        );
        assert!((f.pos_max_m - 1.0).abs() < 1e-12);
        assert!((f.pos_rms_m - ((1.0 + 0.25 + 0.04) / 3.0f64).sqrt()).abs() < 1e-12);
        assert!((f.overshoot_m.unwrap() - 0.5).abs() < 1e-12);
        assert_eq!(f.tau_peak_nm, [0.1, 0.2, 0.0]);
        assert!((f.tau_energy - 3.0 * 0.05 * 0.5).abs() < 1e-12);
        assert!(f.stable);
        let line = to_json(&Cases {
            cases: std::slice::from_ref(&f),
        })
        .unwrap();
        assert!(
            line.starts_with(
                r#"{"cases":[{"diverged_at_s":null,"diverging_from_s":null,"name":"x","#
            ),
            "{line}"
        );
        let json = serde_json::to_value(&f).unwrap();
        let mut keys: Vec<&str> = json
            .as_object()
            .unwrap()
            .keys()
            .map(String::as_str)
            .collect();
        let mut documented = FIGURE_KEYS.to_vec();
        keys.sort_unstable();
        documented.sort_unstable();
        assert_eq!(keys, documented, "exactly the documented keys");
    }
}
