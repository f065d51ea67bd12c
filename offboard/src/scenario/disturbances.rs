//! `[disturbance]`: wind, gusts, drag, motor lag and sensor noise on the plant, and the model
//! errors (mass, inertia) and control delay of the controller's model.

use super::keys::{check, ranged, Invalid};
use protocol::{Airframe, SensorNoise};
use serde::Deserialize;

/// `[disturbance]`: each key, when given, replaces the airframe's value.
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct DisturbanceKeys {
    wind: Option<[f64; 3]>,
    gust_std: Option<f64>,
    gust_time_constant: Option<f64>,
    drag: Option<f64>,
    motor_time_constant: Option<f64>,
    mass_error: Option<f64>,
    inertia_error: Option<f64>,
    pub(super) control_delay: Option<u32>,
    sensor_noise: Option<SensorNoise>,
}

impl DisturbanceKeys {
    /// Puts the plant's disturbances into `plant` and checks the result.
    pub(super) fn apply_to(&self, plant: &mut Airframe) -> Result<(), Invalid> {
        if let Some(w) = self.wind {
            check(
                w.iter().all(|x| x.is_finite() && x.abs() <= 50.0),
                "disturbance.wind",
                || format!("each component must be within 50 m/s, got {w:?}"),
            )?;
            plant.wind = w;
        }
        let d = self;
        let set = |v: Option<f64>, slot: &mut f64| {
            if let Some(v) = v {
                *slot = v;
            }
        };
        set(
            ranged(d.gust_std, "disturbance.gust_std", 0.0, 20.0, " m/s")?,
            &mut plant.gust_std,
        );
        set(
            ranged(
                d.gust_time_constant,
                "disturbance.gust_time_constant",
                0.01,
                100.0,
                " s",
            )?,
            &mut plant.gust_time_constant,
        );
        set(
            ranged(d.drag, "disturbance.drag", 0.0, 100.0, " N s/m")?,
            &mut plant.linear_drag,
        );
        set(
            ranged(
                d.motor_time_constant,
                "disturbance.motor_time_constant",
                0.0,
                1.0,
                " s",
            )?,
            &mut plant.motor_time_constant,
        );
        if let Some(n) = d.sensor_noise {
            plant.sensor_noise = n;
        }
        plant.validate().map_err(|e| {
            let why = e.to_string();
            let field = why
                .trim_start_matches("airframe: ")
                .split_whitespace()
                .next()
                .unwrap_or("")
                .to_string();
            (format!("airframe.{field}"), why)
        })?;
        let moving_air = plant.wind.iter().any(|w| *w != 0.0) || plant.gust_std > 0.0;
        check(
            !moving_air || plant.linear_drag > 0.0,
            "disturbance.drag",
            || "wind and gusts act only through linear drag: give disturbance.drag > 0".into(),
        )
    }

    /// The airframe the controller believes in: the plant's with the mass and inertia errors.
    pub(super) fn model_of(&self, plant: &Airframe) -> Result<Airframe, Invalid> {
        let fraction = " (a fraction)";
        let mass_error = ranged(
            self.mass_error,
            "disturbance.mass_error",
            -0.9,
            10.0,
            fraction,
        )?;
        let inertia_error = ranged(
            self.inertia_error,
            "disturbance.inertia_error",
            -0.9,
            10.0,
            fraction,
        )?;
        let mut model = plant.clone();
        model.mass *= 1.0 + mass_error.unwrap_or(0.0);
        model.inertia = model
            .inertia
            .map(|i| i * (1.0 + inertia_error.unwrap_or(0.0)));
        Ok(model)
    }
}
