//! Frame conversions: the one place where the paper's z-up frames meet MAVLink's z-down frames.
//!
//! Inside both programs the paper's equations hold as written (paper, Section 2):
//! world frame **ENU** (x east, y north, z up, gravity `-g e_z`), body frame **FLU** (x forward,
//! y left, z up), Z-Y-X Euler angles `(phi, theta, psi)` with `R = Rz(psi) Ry(theta) Rx(phi)`.
//!
//! On the wire (MAVLink) the local frame is **NED**, the body frame **FRD**, quaternions are
//! `[w, x, y, z]` rotating FRD into NED, yaw 0 is north and positive yaw is clockwise seen from
//! above.
//!
//! With `T = [[0,1,0],[1,0,0],[0,0,-1]]` (ENU -> NED) and `D = diag(1,-1,-1)` (FLU -> FRD):
//! - world vectors: `p_ned = T p_enu = (p.y, p.x, -p.z)`;
//! - body vectors: `v_frd = D v_flu = (v.x, -v.y, -v.z)`;
//! - attitude: `R_ned_frd = T R_enu_flu D`, which in Z-Y-X Euler angles is
//!   `roll_frd = roll_flu`, `pitch_frd = -pitch_flu`, `yaw_ned = pi/2 - yaw_enu`.
//!
//! Both maps are involutions (`T T = I`, `D D = I`), so each function is its own inverse; the
//! inverse names exist so call sites read in the direction they convert.

use nalgebra::{Matrix3, Quaternion, Rotation3, UnitQuaternion, Vector3};
use std::f64::consts::{FRAC_PI_2, PI};

/// A local horizontal offset given north and east (NED's order, m) as the paper's ENU
/// `[east, north]`, m: how a latitude and longitude placed from home enter the ENU world.
pub fn north_east_to_enu(north: f64, east: f64) -> [f64; 2] {
    [east, north]
}

/// World vector ENU -> NED: `(e, n, u) -> (n, e, -u)`. Positions in m, velocities in m/s, ...
#[inline]
pub fn enu_to_ned(v: &Vector3<f64>) -> Vector3<f64> {
    Vector3::new(v.y, v.x, -v.z)
}

/// World vector NED -> ENU: `(n, e, d) -> (e, n, -d)`.
#[inline]
pub fn ned_to_enu(v: &Vector3<f64>) -> Vector3<f64> {
    Vector3::new(v.y, v.x, -v.z)
}

/// Per-axis optional world vector NED -> ENU (for setpoints whose axes may be ignored).
#[inline]
pub fn ned_to_enu_axes(v: [Option<f64>; 3]) -> [Option<f64>; 3] {
    [v[1], v[0], v[2].map(|z| -z)]
}

/// Per-axis optional world vector ENU -> NED.
#[inline]
pub fn enu_to_ned_axes(v: [Option<f64>; 3]) -> [Option<f64>; 3] {
    [v[1], v[0], v[2].map(|z| -z)]
}

/// Yaw rate, rad/s: about world down (NED) -> about world up (ENU).
#[inline]
pub fn yaw_rate_ned_to_enu(rate: f64) -> f64 {
    -rate
}

/// Yaw rate, rad/s: about world up (ENU) -> about world down (NED).
#[inline]
pub fn yaw_rate_enu_to_ned(rate: f64) -> f64 {
    -rate
}

/// Yaw angle, rad: NED (0 = north, clockwise) -> ENU (0 = east, counter-clockwise).
#[inline]
pub fn yaw_ned_to_enu(yaw: f64) -> f64 {
    wrap_pi(FRAC_PI_2 - yaw)
}

/// Yaw angle, rad: ENU -> NED (the same map).
#[inline]
pub fn yaw_enu_to_ned(yaw: f64) -> f64 {
    wrap_pi(FRAC_PI_2 - yaw)
}

/// Body vector FLU -> FRD: `(f, l, u) -> (f, -l, -u)`. Body rates in rad/s, forces in N, ...
#[inline]
pub fn flu_to_frd(v: &Vector3<f64>) -> Vector3<f64> {
    Vector3::new(v.x, -v.y, -v.z)
}

/// Body vector FRD -> FLU: `(f, r, d) -> (f, -r, -d)`.
#[inline]
pub fn frd_to_flu(v: &Vector3<f64>) -> Vector3<f64> {
    Vector3::new(v.x, -v.y, -v.z)
}

/// Per-axis optional body vector FLU -> FRD (for setpoints whose axes may be ignored).
#[inline]
pub fn flu_to_frd_axes(v: [Option<f64>; 3]) -> [Option<f64>; 3] {
    [v[0], v[1].map(|y| -y), v[2].map(|z| -z)]
}

/// Per-axis optional body vector FRD -> FLU.
#[inline]
pub fn frd_to_flu_axes(v: [Option<f64>; 3]) -> [Option<f64>; 3] {
    [v[0], v[1].map(|y| -y), v[2].map(|z| -z)]
}

fn t_enu_ned() -> UnitQuaternion<f64> {
    // T = [[0,1,0],[1,0,0],[0,0,-1]]: a half turn about (1,1,0)/sqrt(2).
    let m = Matrix3::new(0.0, 1.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, -1.0);
    UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(m))
}

fn d_flu_frd() -> UnitQuaternion<f64> {
    // D = diag(1,-1,-1): a half turn about body x.
    UnitQuaternion::from_quaternion(Quaternion::new(0.0, 1.0, 0.0, 0.0))
}

/// Attitude ENU/FLU -> NED/FRD: `R_ned_frd = T R_enu_flu D`.
pub fn attitude_enu_flu_to_ned_frd(q_enu_flu: &UnitQuaternion<f64>) -> UnitQuaternion<f64> {
    t_enu_ned() * q_enu_flu * d_flu_frd()
}

/// Attitude NED/FRD -> ENU/FLU: `R_enu_flu = T R_ned_frd D` (T and D are their own inverses).
pub fn attitude_ned_frd_to_enu_flu(q_ned_frd: &UnitQuaternion<f64>) -> UnitQuaternion<f64> {
    t_enu_ned() * q_ned_frd * d_flu_frd()
}

/// A vector of MAVLink's heading frame (x forward along the heading, y right, z down: how PX4
/// reads a MAV_FRAME_BODY_NED velocity, turned by the yaw alone) -> world ENU, for a vehicle
/// heading `yaw_enu` (rad, ENU). Velocities in m/s.
pub fn heading_frd_to_enu(v: &Vector3<f64>, yaw_enu: f64) -> Vector3<f64> {
    let yaw_ned = yaw_enu_to_ned(yaw_enu);
    let (s, c) = yaw_ned.sin_cos();
    ned_to_enu(&Vector3::new(c * v.x - s * v.y, s * v.x + c * v.y, v.z))
}

/// A body FRD vector (MAVLink's body frame) -> world ENU, for the attitude `q_enu_flu` (body FLU
/// -> world ENU). Accelerations in m/s^2, ...
pub fn body_frd_to_enu(q_enu_flu: &UnitQuaternion<f64>, v_frd: &Vector3<f64>) -> Vector3<f64> {
    q_enu_flu * frd_to_flu(v_frd)
}

/// Wraps an angle to `(-pi, pi]`, rad.
#[inline]
pub fn wrap_pi(a: f64) -> f64 {
    let w = (a + PI).rem_euclid(2.0 * PI) - PI;
    if w <= -PI {
        w + 2.0 * PI
    } else {
        w
    }
}

/// Z-Y-X Euler angles `(roll, pitch, yaw)` in rad, FLU/ENU -> FRD/NED:
/// `roll_frd = roll_flu`, `pitch_frd = -pitch_flu`, `yaw_ned = pi/2 - yaw_enu` (wrapped).
#[inline]
pub fn euler_enu_flu_to_ned_frd(e: &Vector3<f64>) -> Vector3<f64> {
    Vector3::new(e.x, -e.y, wrap_pi(FRAC_PI_2 - e.z))
}

/// Z-Y-X Euler angles `(roll, pitch, yaw)` in rad, FRD/NED -> FLU/ENU (the same map).
#[inline]
pub fn euler_ned_frd_to_enu_flu(e: &Vector3<f64>) -> Vector3<f64> {
    Vector3::new(e.x, -e.y, wrap_pi(FRAC_PI_2 - e.z))
}

/// Z-Y-X Euler angles `(phi, theta, psi)` of a rotation, `R = Rz(psi) Ry(theta) Rx(phi)`, rad.
#[inline]
pub fn euler_zyx(q: &UnitQuaternion<f64>) -> Vector3<f64> {
    let (r, p, y) = q.euler_angles();
    Vector3::new(r, p, y)
}

/// The rotation `R = Rz(psi) Ry(theta) Rx(phi)` (paper, Section 2) from Z-Y-X Euler angles, rad.
#[inline]
pub fn from_euler_zyx(e: &Vector3<f64>) -> UnitQuaternion<f64> {
    UnitQuaternion::from_euler_angles(e.x, e.y, e.z)
}

/// A quaternion as MAVLink carries it: `[w, x, y, z]`, f32, with `w >= 0` (of the two
/// quaternions of a rotation, the one tools display without surprise).
#[inline]
pub fn quat_to_wire(q: &UnitQuaternion<f64>) -> [f32; 4] {
    let s = if q.w < 0.0 { -1.0 } else { 1.0 };
    [
        (s * q.w) as f32,
        (s * q.i) as f32,
        (s * q.j) as f32,
        (s * q.k) as f32,
    ]
}

/// How far from unit norm a quaternion on the wire may be (DESIGN.md: "unit within 1e-3"); f32
/// rounding of a unit quaternion is about 1e-7.
pub const QUATERNION_TOLERANCE: f64 = 1e-3;

/// A MAVLink `[w, x, y, z]` quaternion, or `None` unless finite and unit within `tol`.
pub fn quat_from_wire(q: [f32; 4], tol: f64) -> Option<UnitQuaternion<f64>> {
    let q = Quaternion::new(q[0] as f64, q[1] as f64, q[2] as f64, q[3] as f64);
    let n = q.norm();
    if !n.is_finite() || (n - 1.0).abs() > tol {
        return None;
    }
    Some(UnitQuaternion::from_quaternion(q))
}

/// WGS-84 equatorial radius, m: the flat-Earth map's scale.
pub const EARTH_RADIUS: f64 = 6_378_137.0;

/// Degrees as the wire's integer degrees x 1e7 (rounded; saturating; NaN is 0).
pub fn degrees_to_e7(degrees: f64) -> i32 {
    (degrees * 1e7).round() as i32
}

/// Degrees as the wire's integer degrees x 1e7 (rounded), `None` when they are not finite or
/// beyond an `i32` (about 214.7 deg).
pub fn degrees_to_e7_checked(degrees: f64) -> Option<i32> {
    let x = (degrees * 1e7).round();
    (x.is_finite() && x.abs() <= f64::from(i32::MAX)).then_some(x as i32)
}

/// The wire's integer degrees x 1e7 as degrees.
pub fn e7_to_degrees(e7: i32) -> f64 {
    e7 as f64 * 1e-7
}

/// Metres as the wire's integer millimetres (rounded; saturating; NaN is 0).
pub fn metres_to_mm(metres: f64) -> i32 {
    (metres * 1e3).round() as i32
}

/// The wire's integer millimetres as metres.
pub fn mm_to_metres(mm: i32) -> f64 {
    mm as f64 * 1e-3
}

/// The latitude and longitude (deg) of a local offset `north`, `east` (m) from the origin at
/// `latitude0`, `longitude0` (deg): flat-Earth, as PX4 SITL's home is used.
pub fn north_east_to_geodetic(
    latitude0: f64,
    longitude0: f64,
    north: f64,
    east: f64,
) -> (f64, f64) {
    let lat = latitude0 + (north / EARTH_RADIUS).to_degrees();
    let lon = longitude0 + (east / (EARTH_RADIUS * latitude0.to_radians().cos())).to_degrees();
    (lat, lon)
}

/// The local offset (north, east), m, of a latitude and longitude (deg) from the origin at
/// `latitude0`, `longitude0`: the inverse of [`north_east_to_geodetic`].
pub fn geodetic_to_north_east(
    latitude0: f64,
    longitude0: f64,
    latitude: f64,
    longitude: f64,
) -> (f64, f64) {
    let north = (latitude - latitude0).to_radians() * EARTH_RADIUS;
    let east = (longitude - longitude0).to_radians() * EARTH_RADIUS * latitude0.to_radians().cos();
    (north, east)
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    const EPS: f64 = 1e-12;

    #[test]
    fn heading_frame_forward_is_the_heading_and_right_is_clockwise_of_it() {
        // Heading north (ENU yaw 90 deg): forward is north, right is east, down is down.
        let north = FRAC_PI_2;
        let f = heading_frd_to_enu(&Vector3::new(1.0, 0.0, 0.0), north);
        assert!(
            close(&f, &Vector3::new(0.0, 1.0, 0.0)),
            "forward = north: {f}"
        );
        let r = heading_frd_to_enu(&Vector3::new(0.0, 1.0, 0.0), north);
        assert!(close(&r, &Vector3::new(1.0, 0.0, 0.0)), "right = east: {r}");
        let d = heading_frd_to_enu(&Vector3::new(0.0, 0.0, 1.0), north);
        assert!(close(&d, &Vector3::new(0.0, 0.0, -1.0)), "down = -up: {d}");
        // Heading east (ENU yaw 0): forward is east, right is south.
        let f = heading_frd_to_enu(&Vector3::new(1.0, 0.0, 0.0), 0.0);
        assert!(
            close(&f, &Vector3::new(1.0, 0.0, 0.0)),
            "forward = east: {f}"
        );
        let r = heading_frd_to_enu(&Vector3::new(0.0, 1.0, 0.0), 0.0);
        assert!(
            close(&r, &Vector3::new(0.0, -1.0, 0.0)),
            "right = south: {r}"
        );
    }

    #[test]
    fn body_frd_forward_right_down_in_the_world() {
        // Level, nose east (identity FLU -> ENU): forward east, right south, down down.
        let q = UnitQuaternion::identity();
        let f = body_frd_to_enu(&q, &Vector3::new(1.0, 0.0, 0.0));
        assert!(close(&f, &Vector3::new(1.0, 0.0, 0.0)), "{f}");
        let r = body_frd_to_enu(&q, &Vector3::new(0.0, 1.0, 0.0));
        assert!(close(&r, &Vector3::new(0.0, -1.0, 0.0)), "{r}");
        let d = body_frd_to_enu(&q, &Vector3::new(0.0, 0.0, 1.0));
        assert!(close(&d, &Vector3::new(0.0, 0.0, -1.0)), "{d}");
        // Pitched nose up 90 deg (FLU pitch -90 deg: nose up is negative pitch about +y left):
        // forward is up.
        let up = from_euler_zyx(&Vector3::new(0.0, -FRAC_PI_2, 0.0));
        let f = body_frd_to_enu(&up, &Vector3::new(1.0, 0.0, 0.0));
        assert!(
            close(&f, &Vector3::new(0.0, 0.0, 1.0)),
            "nose up: forward = up: {f}"
        );
    }

    fn close(a: &Vector3<f64>, b: &Vector3<f64>) -> bool {
        (a - b).norm() < EPS
    }

    #[test]
    fn position_north_east_up() {
        // One metre east, two north, three up.
        let ned = enu_to_ned(&Vector3::new(1.0, 2.0, 3.0));
        assert_eq!(ned, Vector3::new(2.0, 1.0, -3.0), "north, east, down");
        assert_eq!(ned_to_enu(&ned), Vector3::new(1.0, 2.0, 3.0));
    }

    #[test]
    fn body_vector_left_is_minus_right() {
        // A rate about body +y (FLU, left) is a rate about -y (FRD, right): nose down in FLU terms
        // is nose down in FRD terms too.
        let frd = flu_to_frd(&Vector3::new(0.1, 0.2, 0.3));
        assert_eq!(frd, Vector3::new(0.1, -0.2, -0.3));
        assert_eq!(frd_to_flu(&frd), Vector3::new(0.1, 0.2, 0.3));
    }

    #[test]
    fn level_facing_east_is_yaw_90_ned() {
        // ENU yaw 0 is nose east; in NED east is yaw +90 deg.
        let q = attitude_enu_flu_to_ned_frd(&UnitQuaternion::identity());
        let e = euler_zyx(&q);
        assert!(close(&e, &Vector3::new(0.0, 0.0, FRAC_PI_2)), "{e}");
    }

    #[test]
    fn facing_north_is_yaw_zero_ned() {
        let q = attitude_enu_flu_to_ned_frd(&from_euler_zyx(&Vector3::new(0.0, 0.0, FRAC_PI_2)));
        let e = euler_zyx(&q);
        assert!(e.norm() < EPS, "{e}");
    }

    #[test]
    fn rolled_right_is_positive_roll_in_both() {
        // Rolled right: the right side goes down. In FLU that is +x rotation (left side up).
        let q_flu = from_euler_zyx(&Vector3::new(0.2, 0.0, 0.0));
        let left_wing_world = q_flu * Vector3::new(0.0, 1.0, 0.0);
        assert!(left_wing_world.z > 0.0, "left wing up when rolled right");
        let e = euler_zyx(&attitude_enu_flu_to_ned_frd(&q_flu));
        assert!((e.x - 0.2).abs() < EPS, "roll_frd = roll_flu: {e}");
    }

    #[test]
    fn nose_up_is_positive_pitch_frd_negative_flu() {
        // Nose up: the body x axis points up.
        let q_flu = from_euler_zyx(&Vector3::new(0.0, -0.3, 0.0));
        let nose_world = q_flu * Vector3::new(1.0, 0.0, 0.0);
        assert!(nose_world.z > 0.0, "negative FLU pitch is nose up");
        let q_frd = attitude_enu_flu_to_ned_frd(&q_flu);
        let e = euler_zyx(&q_frd);
        assert!((e.y - 0.3).abs() < EPS, "positive FRD pitch: {e}");
        let nose_ned = q_frd * Vector3::new(1.0, 0.0, 0.0);
        assert!(nose_ned.z < 0.0, "nose up is -down in NED");
    }

    #[test]
    fn yaw_left_is_negative_yaw_rate_ned() {
        // ENU yaw grows counter-clockwise; NED yaw grows clockwise.
        let a = euler_enu_flu_to_ned_frd(&Vector3::new(0.0, 0.0, 0.1));
        let b = euler_enu_flu_to_ned_frd(&Vector3::new(0.0, 0.0, 0.2));
        assert!(b.z < a.z);
    }

    #[test]
    fn wire_quaternion_has_non_negative_w_and_the_same_rotation() {
        let q = UnitQuaternion::from_quaternion(Quaternion::new(
            -std::f64::consts::FRAC_1_SQRT_2,
            0.0,
            0.0,
            -std::f64::consts::FRAC_1_SQRT_2,
        ));
        let w = quat_to_wire(&q);
        assert!(w[0] > 0.0 && w[3] > 0.0);
        assert!(
            quat_from_wire(w, QUATERNION_TOLERANCE)
                .unwrap()
                .angle_to(&q)
                < 1e-6
        );
    }

    #[test]
    fn wire_quaternion_rejects_non_unit_and_nan() {
        assert!(quat_from_wire([1.0, 0.0, 0.0, 0.0], 1e-3).is_some());
        assert!(quat_from_wire([0.0; 4], 1e-3).is_none());
        assert!(quat_from_wire([f32::NAN, 0.0, 0.0, 0.0], 1e-3).is_none());
        assert!(quat_from_wire([1.01, 0.0, 0.0, 0.0], 1e-3).is_none());
        assert!(quat_from_wire([1.0005, 0.0, 0.0, 0.0], 1e-3).is_some());
    }

    #[test]
    fn per_axis_setpoints_and_yaw() {
        // North 1 m, east unset, down 2 m -> east unset, north 1 m, up -2 m.
        let enu = ned_to_enu_axes([Some(1.0), None, Some(2.0)]);
        assert_eq!(enu, [None, Some(1.0), Some(-2.0)]);
        assert_eq!(enu_to_ned_axes(enu), [Some(1.0), None, Some(2.0)]);
        // Facing east: NED yaw +90 deg, ENU yaw 0.
        assert!(yaw_ned_to_enu(FRAC_PI_2).abs() < EPS);
        assert!((yaw_enu_to_ned(0.0) - FRAC_PI_2).abs() < EPS);
        // Facing west: NED -90 deg, ENU 180 deg.
        assert!((yaw_ned_to_enu(-FRAC_PI_2).abs() - PI).abs() < EPS);
    }

    #[test]
    fn per_axis_body_rates_keep_roll_and_flip_pitch_and_yaw() {
        // Rolling right is positive in both; nose-up is -y in FLU, +y in FRD; yawing left is +z
        // in FLU (up), -z in FRD (down). An ignored axis stays ignored.
        let frd = flu_to_frd_axes([Some(0.5), Some(-0.25), None]);
        assert_eq!(frd, [Some(0.5), Some(0.25), None]);
        assert_eq!(frd_to_flu_axes(frd), [Some(0.5), Some(-0.25), None]);
        let full = Vector3::new(0.1, 0.2, 0.3);
        let axes = flu_to_frd_axes([Some(full.x), Some(full.y), Some(full.z)]);
        let vec = flu_to_frd(&full);
        assert_eq!(
            axes,
            [Some(vec.x), Some(vec.y), Some(vec.z)],
            "same map as vectors"
        );
    }

    #[test]
    fn yaw_rate_to_the_left_is_positive_enu_negative_ned() {
        // Turning counter-clockwise seen from above (left) makes ENU yaw grow and NED yaw shrink.
        let enu_rate = 0.4;
        let ned_rate = yaw_rate_enu_to_ned(enu_rate);
        assert!(ned_rate < 0.0);
        let dt = 0.1;
        let before = yaw_enu_to_ned(0.3);
        let after = yaw_enu_to_ned(0.3 + enu_rate * dt);
        assert!((wrap_pi(after - before) - ned_rate * dt).abs() < EPS);
        assert_eq!(yaw_rate_ned_to_enu(ned_rate), enu_rate);
    }

    #[test]
    fn wrap_pi_range() {
        assert!((wrap_pi(3.0 * PI) - PI).abs() < EPS);
        assert!((wrap_pi(-PI) - PI).abs() < EPS);
        assert!((wrap_pi(0.5) - 0.5).abs() < EPS);
        assert!((wrap_pi(-0.5 - 4.0 * PI) + 0.5).abs() < 1e-9);
    }

    proptest! {
        /// The rotation map and the Euler map agree, and sending a world vector through either
        /// path gives the same NED vector (checked to 1e-12).
        #[test]
        fn attitude_map_matches_euler_and_vector_maps(
            r in -1.5f64..1.5, p in -1.5f64..1.5, y in -3.1f64..3.1,
            vx in -10.0f64..10.0, vy in -10.0f64..10.0, vz in -10.0f64..10.0,
        ) {
            let e = Vector3::new(r, p, y);
            let q_enu = from_euler_zyx(&e);
            let q_ned = attitude_enu_flu_to_ned_frd(&q_enu);
            let e_ned = euler_zyx(&q_ned);
            let expect = euler_enu_flu_to_ned_frd(&e);
            prop_assert!((e_ned.x - expect.x).abs() < 1e-9);
            prop_assert!((e_ned.y - expect.y).abs() < 1e-9);
            prop_assert!(wrap_pi(e_ned.z - expect.z).abs() < 1e-9);
            // R_ned_frd v_frd == T (R_enu_flu v_flu)
            let v_flu = Vector3::new(vx, vy, vz);
            let lhs = q_ned * flu_to_frd(&v_flu);
            let rhs = enu_to_ned(&(q_enu * v_flu));
            prop_assert!((lhs - rhs).norm() < 1e-9);
            // Round trips.
            let back = attitude_ned_frd_to_enu_flu(&q_ned);
            prop_assert!(back.angle_to(&q_enu) < 1e-9);
            let eb = euler_ned_frd_to_enu_flu(&e_ned);
            prop_assert!((eb.x - r).abs() < 1e-9 && (eb.y - p).abs() < 1e-9);
            prop_assert!(wrap_pi(eb.z - y).abs() < 1e-9);
        }
    }

    #[test]
    fn north_of_home_is_plus_y_and_east_plus_x_in_enu() {
        assert_eq!(north_east_to_enu(3.0, 0.0), [0.0, 3.0]);
        assert_eq!(north_east_to_enu(0.0, -2.0), [-2.0, 0.0]);
        // The same axes as a full NED vector converted.
        let v = ned_to_enu(&Vector3::new(3.0, -2.0, 0.0));
        assert_eq!(north_east_to_enu(3.0, -2.0), [v.x, v.y]);
    }

    #[test]
    fn degrees_e7_and_millimetres_round_trip_and_keep_their_sign() {
        assert_eq!(degrees_to_e7(47.397_742_1), 473_977_421);
        assert_eq!(degrees_to_e7(-122.5), -1_225_000_000);
        assert_eq!(e7_to_degrees(-1_225_000_000), -122.5);
        for deg in [-179.999_999_9, -0.000_000_1, 0.0, 8.545_594, 89.999_999_9] {
            assert!(
                (e7_to_degrees(degrees_to_e7(deg)) - deg).abs() <= 0.5e-7,
                "{deg}"
            );
        }
        // Out of range saturates; NaN is 0, as Rust's float-to-int casts are.
        assert_eq!(degrees_to_e7(1e6), i32::MAX);
        assert_eq!(degrees_to_e7(f64::NAN), 0);
        assert_eq!(degrees_to_e7_checked(-122.5), Some(-1_225_000_000));
        assert_eq!(degrees_to_e7_checked(215.0), None);
        assert_eq!(degrees_to_e7_checked(f64::INFINITY), None);
        assert_eq!(metres_to_mm(488.0), 488_000);
        assert_eq!(metres_to_mm(-0.0015), -2);
        assert_eq!(mm_to_metres(-2_500), -2.5);
    }

    #[test]
    fn north_and_east_offsets_go_north_and_east_and_come_back() {
        let (lat0, lon0) = (47.397742, 8.545594);
        let (lat, lon) = north_east_to_geodetic(lat0, lon0, 100.0, -50.0);
        assert!(lat > lat0, "north raises the latitude");
        assert!(lon < lon0, "west lowers the longitude");
        // 1 deg of latitude is about 111.3 km.
        assert!(((lat - lat0) * 111_319.5 - 100.0).abs() < 0.1);
        let (north, east) = geodetic_to_north_east(lat0, lon0, lat, lon);
        assert!((north - 100.0).abs() < 1e-6 && (east + 50.0).abs() < 1e-6);
    }
}
