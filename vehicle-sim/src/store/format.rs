//! The text of the stored files, without I/O: parameters as `NAME = value` lines, and each of
//! mission, geofence and rally points as a QGC WPL 110 list (the plain-text waypoint format QGC
//! and MAVProxy read and write). Every error names the file and the line.

use super::StoreError;
use crate::home::is_global;
use mavlink::dialects::common::{MavCmd, MavFrame, MavMissionType, MISSION_ITEM_INT_DATA};
use num_traits::FromPrimitive;
use protocol::frames;

/// The first line of a QGC WPL 110 file.
pub const WPL_HEADER: &str = "QGC WPL 110";

/// `NAME = value` lines, in `values`' order.
pub fn params_text(values: &[(&str, f64)]) -> String {
    let mut s = String::from("# vehicle-sim parameters changed from the defaults: NAME = value\n");
    for (name, value) in values {
        s.push_str(&format!("{name} = {value}\n"));
    }
    s
}

/// Parses `params_text`'s lines of `file` (`#` comments and blank lines allowed): (name,
/// value, line number).
pub fn parse_params(file: &str, text: &str) -> Result<Vec<(String, f64, usize)>, StoreError> {
    let mut out = Vec::new();
    for (i, line) in text.lines().enumerate() {
        let at = |why: String| StoreError::Bad {
            file: file.to_string(),
            line: i + 1,
            why,
        };
        let line = line.trim();
        if line.is_empty() || line.starts_with('#') {
            continue;
        }
        let (name, value) = line
            .split_once('=')
            .ok_or_else(|| at(format!("expected NAME = value, got {line:?}")))?;
        let value: f64 = value
            .trim()
            .parse()
            .map_err(|_| at(format!("{:?} is not a number", value.trim())))?;
        out.push((name.trim().to_string(), value, i + 1));
    }
    Ok(out)
}

/// MISSION_ITEM_INT's scale of x and y in a local frame: 1e4 per metre (in a global frame they
/// are degrees x 1e7, converted by `protocol::frames`).
const LOCAL_SCALE: f64 = 1e4;

/// MISSION_ITEM_INT's x or y as the file writes it: degrees, or metres in a local frame.
fn to_text(frame: MavFrame, v: i32) -> f64 {
    if is_global(frame) {
        frames::e7_to_degrees(v)
    } else {
        f64::from(v) / LOCAL_SCALE
    }
}

/// The file's degrees (or metres) as MISSION_ITEM_INT's x or y; `None` beyond an `i32`.
fn from_text(frame: MavFrame, v: f64) -> Option<i32> {
    if is_global(frame) {
        frames::degrees_to_e7_checked(v)
    } else {
        let x = (v * LOCAL_SCALE).round();
        (x.is_finite() && x.abs() <= f64::from(i32::MAX)).then_some(x as i32)
    }
}

/// A QGC WPL 110 list of `items` (x and y in degrees, or metres in a local frame).
pub fn plan_text(items: &[MISSION_ITEM_INT_DATA]) -> String {
    let mut s = format!("{WPL_HEADER}\n");
    for it in items {
        s.push_str(&format!(
            "{}\t{}\t{}\t{}\t{}\t{}\t{}\t{}\t{:.7}\t{:.7}\t{}\t{}\n",
            it.seq,
            it.current,
            it.frame as u32,
            it.command as u32,
            it.param1,
            it.param2,
            it.param3,
            it.param4,
            to_text(it.frame, it.x),
            to_text(it.frame, it.y),
            it.z,
            it.autocontinue
        ));
    }
    s
}

/// Parses a QGC WPL 110 list of `file` into items of `mission_type`, numbered in order.
pub fn parse_plan(
    file: &str,
    text: &str,
    mission_type: MavMissionType,
) -> Result<Vec<MISSION_ITEM_INT_DATA>, StoreError> {
    let mut lines = text.lines().enumerate();
    let bad = |line: usize, why: String| StoreError::Bad {
        file: file.to_string(),
        line,
        why,
    };
    match lines.next() {
        Some((_, l)) if l.trim() == WPL_HEADER => {}
        _ => return Err(bad(1, format!("expected {WPL_HEADER:?}"))),
    }
    let mut items = Vec::new();
    for (i, line) in lines {
        let at = |why: String| bad(i + 1, why);
        if line.trim().is_empty() {
            continue;
        }
        let f: Vec<&str> = line.split_whitespace().collect();
        if f.len() != 12 {
            return Err(at(format!("expected 12 fields, got {}", f.len())));
        }
        let num = |k: usize| -> Result<f64, StoreError> {
            f[k].parse::<f64>()
                .map_err(|_| at(format!("field {}: {:?} is not a number", k + 1, f[k])))
        };
        let frame = MavFrame::from_f64(num(2)?)
            .ok_or_else(|| at(format!("field 3: no MAV_FRAME {}", f[2])))?;
        let command =
            MavCmd::from_f64(num(3)?).ok_or_else(|| at(format!("field 4: no MAV_CMD {}", f[3])))?;
        let int = |v: f64, field: usize| -> Result<i32, StoreError> {
            from_text(frame, v).ok_or_else(|| at(format!("field {field}: {v} is out of range")))
        };
        items.push(MISSION_ITEM_INT_DATA {
            param1: num(4)? as f32,
            param2: num(5)? as f32,
            param3: num(6)? as f32,
            param4: num(7)? as f32,
            x: int(num(8)?, 9)?,
            y: int(num(9)?, 10)?,
            z: num(10)? as f32,
            seq: items.len() as u16,
            command,
            target_system: 0,
            target_component: 0,
            frame,
            current: u8::from(num(1)? != 0.0),
            autocontinue: u8::from(num(11)? != 0.0),
            mission_type,
        });
    }
    Ok(items)
}

#[cfg(test)]
mod tests {
    use super::*;
    use MavMissionType::*;

    fn item(seq: u16, frame: MavFrame, command: MavCmd, x: i32, y: i32) -> MISSION_ITEM_INT_DATA {
        MISSION_ITEM_INT_DATA {
            param1: 2.5,
            param2: 0.0,
            param3: 0.0,
            param4: f32::NAN,
            x,
            y,
            z: 12.25,
            seq,
            command,
            target_system: 0,
            target_component: 0,
            frame,
            current: 0,
            autocontinue: 1,
            mission_type: MAV_MISSION_TYPE_MISSION,
        }
    }

    #[test]
    fn a_plan_reads_back_as_written_to_the_last_unit_of_its_integers() {
        let items = vec![
            item(
                0,
                MavFrame::MAV_FRAME_GLOBAL_RELATIVE_ALT,
                MavCmd::MAV_CMD_NAV_WAYPOINT,
                473_977_421,
                -1_225_436_789,
            ),
            item(
                1,
                MavFrame::MAV_FRAME_LOCAL_NED,
                MavCmd::MAV_CMD_NAV_LAND,
                -12_345,
                7,
            ),
        ];
        let text = plan_text(&items);
        assert!(
            text.starts_with("QGC WPL 110\n0\t0\t3\t16\t2.5\t0\t0\tNaN\t47.3977421\t-122.5436789")
        );
        let back = parse_plan("mission.waypoints", &text, MAV_MISSION_TYPE_MISSION).unwrap();
        assert_eq!(back.len(), 2);
        for (a, b) in items.iter().zip(&back) {
            assert_eq!(
                (a.x, a.y, a.z, a.command, a.frame),
                (b.x, b.y, b.z, b.command, b.frame)
            );
            assert!(b.param4.is_nan());
        }
    }

    #[test]
    fn a_bad_plan_names_its_file_and_line() {
        let err = |t: &str| {
            parse_plan("fence.waypoints", t, MAV_MISSION_TYPE_FENCE)
                .unwrap_err()
                .to_string()
        };
        assert_eq!(
            err("QGC WPL 100\n"),
            "fence.waypoints:1: expected \"QGC WPL 110\""
        );
        let good = "0\t0\t0\t5001\t4\t0\t0\t0\t47.0\t8.0\t0\t1";
        assert!(err(&format!(
            "QGC WPL 110\n{good}\n0\t0\t0\t5001\t4\t0\t0\t0\t47.0\n"
        ))
        .starts_with("fence.waypoints:3: expected 12 fields"));
        assert!(err(&format!(
            "QGC WPL 110\n\n{}\n",
            good.replace("5001", "99999")
        ))
        .starts_with("fence.waypoints:3: field 4: no MAV_CMD"));
        assert!(
            err(&format!("QGC WPL 110\n{}\n", good.replace("47.0", "north")))
                .starts_with("fence.waypoints:2: field 9")
        );
        assert!(
            err(&format!("QGC WPL 110\n{}\n", good.replace("47.0", "1e9")))
                .contains("out of range")
        );
    }

    #[test]
    fn parameters_read_back_and_a_bad_line_is_named() {
        let text = params_text(&[("BAT1_CAPACITY", 1e6), ("SIM_MASS", 0.5)]);
        let back = parse_params("params.toml", &text).unwrap();
        assert_eq!(back[0], ("BAT1_CAPACITY".into(), 1e6, 2));
        assert_eq!(back[1], ("SIM_MASS".into(), 0.5, 3));
        let e = parse_params("params.toml", "# x\n\nSIM_MASS 0.5\n").unwrap_err();
        assert!(
            e.to_string()
                .starts_with("params.toml:3: expected NAME = value"),
            "{e}"
        );
        let e = parse_params("params.toml", "SIM_MASS = heavy\n").unwrap_err();
        assert_eq!(e.to_string(), "params.toml:1: \"heavy\" is not a number");
    }
}
