//! Unit conversions of the wire. Inside both programs everything is SI (rad/s); MAVLink's
//! ESC_STATUS carries rotor speeds in revolutions per minute.

use std::f64::consts::PI;

/// Rotor speed rad/s -> rpm, rounded to the nearest whole rpm as ESC_STATUS carries it.
#[inline]
pub fn rad_s_to_rpm(w: f64) -> i32 {
    (w * 60.0 / (2.0 * PI)).round() as i32
}

/// Rotor speed rpm -> rad/s.
#[inline]
pub fn rpm_to_rad_s(rpm: i32) -> f64 {
    rpm as f64 * 2.0 * PI / 60.0
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn one_revolution_per_second_is_60_rpm() {
        assert_eq!(rad_s_to_rpm(2.0 * PI), 60);
        assert!((rpm_to_rad_s(60) - 2.0 * PI).abs() < 1e-12);
        // Round trip within half an rpm at the Table 1 hover speed (620.6 rad/s).
        let w = 620.6;
        assert!((rpm_to_rad_s(rad_s_to_rpm(w)) - w).abs() < 0.5 * 2.0 * PI / 60.0);
    }
}
