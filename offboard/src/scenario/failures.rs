//! `[[failure]]`: failures injected at a time of the flight, sent to the vehicle as
//! MAV_CMD_INJECT_FAILURE (PX4's failure injection; vehicle-sim takes the same command). Names
//! as PX4's `failure` shell command spells them (`protocol::failure`, the table the vehicle
//! reads too).

use super::keys::{check, Invalid};
use protocol::failure;
use serde::Deserialize;

/// One `[[failure]]` as written.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct FailureKey {
    /// Seconds into the trajectory.
    at: f64,
    unit: String,
    #[serde(rename = "type")]
    kind: String,
    /// 0 (or absent): all instances; n: the n-th (motor n).
    #[serde(default)]
    instance: u8,
}

/// A failure to inject at `at` s into the trajectory.
#[derive(Debug, Clone, PartialEq)]
pub struct ScheduledFailure {
    /// s from the trajectory's start.
    pub at: f64,
    /// FAILURE_UNIT.
    pub unit: u8,
    /// FAILURE_TYPE.
    pub kind: u8,
    /// 0 all, n the n-th.
    pub instance: u8,
    /// "motor 1 off", for the log.
    pub what: String,
}

impl ScheduledFailure {
    /// MAV_CMD_INJECT_FAILURE's seven parameters.
    pub fn params(&self) -> [f32; 7] {
        [
            self.unit as f32,
            self.kind as f32,
            self.instance as f32,
            0.0,
            0.0,
            0.0,
            0.0,
        ]
    }
}

impl FailureKey {
    /// Checks one entry (the `i`-th) against the run's `duration` (s).
    pub(super) fn resolve(&self, i: usize, duration: f64) -> Result<ScheduledFailure, Invalid> {
        let key = |k: &str| format!("failure[{i}].{k}");
        check(
            self.at.is_finite() && (0.0..duration).contains(&self.at),
            &key("at"),
            || format!("must be in [0, {duration}) s, got {}", self.at),
        )?;
        let unit = failure::unit_named(&self.unit).ok_or_else(|| {
            (
                key("unit"),
                format!(
                    "{:?} is none of {}",
                    self.unit,
                    failure::names(&failure::UNITS)
                ),
            )
        })? as u8;
        let kind = failure::type_named(&self.kind).ok_or_else(|| {
            (
                key("type"),
                format!(
                    "{:?} is none of {}",
                    self.kind,
                    failure::names(&failure::TYPES)
                ),
            )
        })? as u8;
        let which = match self.instance {
            0 => String::new(),
            n => format!(" {n}"),
        };
        Ok(ScheduledFailure {
            at: self.at,
            unit,
            kind,
            instance: self.instance,
            what: format!("{}{which} {}", self.unit, self.kind),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn key(at: f64, unit: &str, kind: &str, instance: u8) -> FailureKey {
        FailureKey {
            at,
            unit: unit.into(),
            kind: kind.into(),
            instance,
        }
    }

    #[test]
    fn names_become_mavlinks_codes() {
        let f = key(10.0, "motor", "off", 1).resolve(0, 60.0).unwrap();
        assert_eq!(f.params()[..3], [101.0, 1.0, 1.0]);
        assert_eq!(f.what, "motor 1 off");
        let f = key(0.0, "gps", "wrong", 0).resolve(0, 60.0).unwrap();
        assert_eq!((f.unit, f.kind, f.what.as_str()), (4, 4, "gps wrong"));
    }

    #[test]
    fn bad_entries_name_their_key() {
        let e = key(10.0, "rotor", "off", 1).resolve(2, 60.0).unwrap_err();
        assert_eq!(e.0, "failure[2].unit");
        assert!(e.1.contains("motor"), "{}", e.1);
        assert_eq!(
            key(10.0, "gps", "broken", 0)
                .resolve(0, 60.0)
                .unwrap_err()
                .0,
            "failure[0].type"
        );
        assert_eq!(
            key(60.0, "gps", "off", 0).resolve(0, 60.0).unwrap_err().0,
            "failure[0].at"
        );
        assert!(key(f64::NAN, "gps", "off", 0).resolve(0, 60.0).is_err());
    }
}
