//! A trajectory as a scenario file names it (`[trajectory]`, `kind = ...`), checked and built.

use super::csv::CsvTrajectory;
use super::{Circle, FigureEight, Hover, MinimumJerk, Rectangle, Trajectory};
use nalgebra::Vector3;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// The trajectories a scenario can fly. Lengths in m (ENU), times in s, angles in rad.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "kebab-case", deny_unknown_fields)]
pub enum TrajectorySpec {
    /// Hold `position` at `yaw` for `duration`.
    Hover {
        /// m, ENU.
        #[serde(default)]
        position: [f64; 3],
        /// rad.
        #[serde(default)]
        yaw: f64,
        /// s.
        #[serde(default = "sixty")]
        duration: f64,
    },
    /// The paper's Section 5 rectangle (60 s), at `altitude`.
    Rectangle {
        /// m.
        #[serde(default)]
        altitude: f64,
    },
    /// A circle, see [`Circle`].
    Circle {
        /// m.
        radius: f64,
        /// s per lap.
        period: f64,
        /// m, ENU (x, y).
        #[serde(default)]
        centre: [f64; 2],
        /// m.
        #[serde(default)]
        altitude: f64,
        /// Laps.
        #[serde(default = "one")]
        laps: f64,
        /// rad.
        #[serde(default)]
        yaw: f64,
    },
    /// A figure-eight, see [`FigureEight`].
    FigureEight {
        /// m.
        half_length: f64,
        /// m.
        half_width: f64,
        /// s per figure.
        period: f64,
        /// m, ENU (x, y).
        #[serde(default)]
        centre: [f64; 2],
        /// m.
        #[serde(default)]
        altitude: f64,
        /// Figures.
        #[serde(default = "one")]
        laps: f64,
        /// rad.
        #[serde(default)]
        yaw: f64,
    },
    /// Minimum-jerk segments, see [`MinimumJerk`]: `durations` (one per segment) or a mean
    /// `speed`.
    Waypoints {
        /// m, ENU.
        points: Vec<[f64; 3]>,
        /// s, one per segment.
        #[serde(default)]
        durations: Option<Vec<f64>>,
        /// m/s, mean speed of each segment.
        #[serde(default)]
        speed: Option<f64>,
        /// rad.
        #[serde(default)]
        yaw: f64,
    },
    /// A CSV time series, see [`CsvTrajectory`]; `file` relative to the scenario file.
    Csv {
        /// The CSV file.
        file: PathBuf,
    },
}

fn sixty() -> f64 {
    60.0
}
fn one() -> f64 {
    1.0
}

impl Default for TrajectorySpec {
    /// The paper's rectangle.
    fn default() -> Self {
        TrajectorySpec::Rectangle { altitude: 0.0 }
    }
}

/// A value of a trajectory key that cannot be flown: `(key, why)`.
pub type Invalid = (&'static str, String);

fn positive(key: &'static str, v: f64) -> Result<(), Invalid> {
    if v.is_finite() && v > 0.0 {
        Ok(())
    } else {
        Err((key, format!("must be finite and > 0, got {v}")))
    }
}

fn finite(key: &'static str, v: &[f64]) -> Result<(), Invalid> {
    if v.iter().all(|x| x.is_finite() && x.abs() <= 1e4) {
        Ok(())
    } else {
        Err((key, format!("must be finite and within 10 km, got {v:?}")))
    }
}

/// A curve's centre (m, ENU x, y), altitude (m) and yaw (rad) must be finite and near.
fn placed(centre: &[f64; 2], altitude: f64, yaw: f64) -> Result<(), Invalid> {
    finite("centre", centre)?;
    finite("altitude", &[altitude])?;
    finite("yaw", &[yaw])
}

impl TrajectorySpec {
    /// The `kind` as written in a scenario.
    pub fn kind(&self) -> &'static str {
        match self {
            TrajectorySpec::Hover { .. } => "hover",
            TrajectorySpec::Rectangle { .. } => "rectangle",
            TrajectorySpec::Circle { .. } => "circle",
            TrajectorySpec::FigureEight { .. } => "figure-eight",
            TrajectorySpec::Waypoints { .. } => "waypoints",
            TrajectorySpec::Csv { .. } => "csv",
        }
    }

    /// Builds the trajectory; `base` is the folder relative paths start from. Errors name the
    /// key (under `trajectory.`) and why.
    pub fn build(&self, base: &Path) -> Result<Arc<dyn Trajectory>, Invalid> {
        Ok(match self {
            TrajectorySpec::Hover {
                position,
                yaw,
                duration,
            } => {
                finite("position", position)?;
                finite("yaw", &[*yaw])?;
                positive("duration", *duration)?;
                Arc::new(Hover {
                    position: Vector3::from(*position),
                    yaw: *yaw,
                    duration: *duration,
                })
            }
            TrajectorySpec::Rectangle { altitude } => {
                finite("altitude", &[*altitude])?;
                Arc::new(Rectangle {
                    altitude: *altitude,
                })
            }
            TrajectorySpec::Circle { .. } | TrajectorySpec::FigureEight { .. } => {
                return self.curve()
            }
            TrajectorySpec::Waypoints {
                points,
                durations,
                speed,
                yaw,
            } => Arc::new(waypoints(points, durations.as_deref(), *speed, *yaw)?),
            TrajectorySpec::Csv { file } => {
                let path = base.join(file);
                Arc::new(CsvTrajectory::load(&path).map_err(|e| ("file", e))?)
            }
        })
    }

    /// The closed curves (circle, figure-eight), checked. Asked of another trajectory, it
    /// says so.
    fn curve(&self) -> Result<Arc<dyn Trajectory>, Invalid> {
        Ok(match self {
            TrajectorySpec::Circle {
                radius,
                period,
                centre,
                altitude,
                laps,
                yaw,
            } => {
                positive("radius", *radius)?;
                positive("period", *period)?;
                positive("laps", *laps)?;
                placed(centre, *altitude, *yaw)?;
                Arc::new(Circle {
                    radius: *radius,
                    period: *period,
                    centre: *centre,
                    altitude: *altitude,
                    laps: *laps,
                    yaw: *yaw,
                })
            }
            TrajectorySpec::FigureEight {
                half_length,
                half_width,
                period,
                centre,
                altitude,
                laps,
                yaw,
            } => {
                positive("half_length", *half_length)?;
                positive("half_width", *half_width)?;
                positive("period", *period)?;
                positive("laps", *laps)?;
                placed(centre, *altitude, *yaw)?;
                Arc::new(FigureEight {
                    half_length: *half_length,
                    half_width: *half_width,
                    period: *period,
                    centre: *centre,
                    altitude: *altitude,
                    laps: *laps,
                    yaw: *yaw,
                })
            }
            other => return Err(("kind", format!("{} is not a closed curve", other.kind()))),
        })
    }
}

/// Minimum-jerk waypoints with `durations` (one per segment) or a mean `speed`, checked.
fn waypoints(
    points: &[[f64; 3]],
    durations: Option<&[f64]>,
    speed: Option<f64>,
    yaw: f64,
) -> Result<MinimumJerk, Invalid> {
    if points.len() < 2 {
        return Err(("points", format!("needs at least 2, got {}", points.len())));
    }
    for p in points {
        finite("points", p)?;
    }
    let points: Vec<Vector3<f64>> = points.iter().map(|p| Vector3::from(*p)).collect();
    let durations = match (durations, speed) {
        (Some(d), None) => {
            if d.len() + 1 != points.len() {
                let why = format!(
                    "needs one per segment ({}), got {}",
                    points.len() - 1,
                    d.len()
                );
                return Err(("durations", why));
            }
            for x in d {
                positive("durations", *x)?;
            }
            d.to_vec()
        }
        (None, Some(s)) => {
            positive("speed", s)?;
            MinimumJerk::durations_at(&points, s)
        }
        _ => {
            let why = "give exactly one of `durations` and `speed`".into();
            return Err(("durations", why));
        }
    };
    MinimumJerk::new(points, &durations, yaw).ok_or(("yaw", format!("must be finite, got {yaw}")))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_kind_builds_and_names_itself() {
        let dir = std::env::temp_dir().join(format!("traj-spec-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        std::fs::write(dir.join("t.csv"), "t,x,y,z\n0,0,0,0\n1,1,0,0\n2,2,0,0\n").unwrap();
        let specs = [
            "kind = \"hover\"\nposition = [1, 2, 3]",
            "kind = \"rectangle\"",
            "kind = \"circle\"\nradius = 5.0\nperiod = 20.0",
            "kind = \"figure-eight\"\nhalf_length = 5.0\nhalf_width = 2.0\nperiod = 30.0",
            "kind = \"waypoints\"\npoints = [[0, 0, 0], [5, 0, 1]]\nspeed = 1.0",
            "kind = \"csv\"\nfile = \"t.csv\"",
        ];
        for text in specs {
            let spec: TrajectorySpec = toml::from_str(text).unwrap();
            let t = spec.build(&dir).unwrap();
            assert_eq!(t.name(), spec.kind(), "{text}");
            assert!(t.duration() > 0.0);
        }
        std::fs::remove_dir_all(&dir).ok();
    }

    #[test]
    fn unusable_values_name_their_key() {
        let here = Path::new(".");
        let bad = |text: &str| {
            let spec: TrajectorySpec = toml::from_str(text).unwrap();
            spec.build(here).err().unwrap().0
        };
        assert_eq!(
            bad("kind = \"circle\"\nradius = -1.0\nperiod = 20.0"),
            "radius"
        );
        assert_eq!(
            bad("kind = \"waypoints\"\npoints = [[0, 0, 0], [5, 0, 1]]"),
            "durations"
        );
        assert_eq!(
            bad("kind = \"waypoints\"\npoints = [[0, 0, 0], [5, 0, 1]]\ndurations = [1, 2]"),
            "durations"
        );
        assert_eq!(bad("kind = \"csv\"\nfile = \"/no/such.csv\""), "file");
        let e = toml::from_str::<TrajectorySpec>(
            "kind = \"circle\"\nradius = 1.0\nperiod = 2.0\nradiuss = 3",
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains("radiuss"), "{e}");
    }
}
