"""MAVSDK calls a PX4 quadrotor serves beyond the basic flight, in both forms,
against the real vehicle-sim binary, each with the effect PX4 gives it:

- `action.goto_location` (MAV_CMD_DO_REPOSITION as COMMAND_INT): HOLD, then flies to the
  point and altitude and turns to the heading; a position that is not one is DENIED and
  changes nothing;
- `offboard.set_velocity_body` (SET_POSITION_TARGET_LOCAL_NED in MAV_FRAME_BODY_NED): OFFBOARD
  starts, and forward and right are the vehicle's own;
- `geofence.upload_geofence`: flying out of the polygon stops the vehicle in HOLD at the fence
  (GF_ACTION 2, PX4's default);
- `mission_raw.upload_rally_points`: `return_to_launch` lands at the rally point when it is
  closer than home (RTL_TYPE 0);
- `action.do_orbit` (MAV_CMD_DO_ORBIT): the vehicle circles the centre at the radius and speed,
  clockwise for a positive radius, facing the centre;
- `failure.inject` (MAV_CMD_INJECT_FAILURE): GPS off reported as no fix; refused with
  SYS_FAILURE_EN 0; the battery forced empty lands the vehicle (COM_LOW_BAT_ACT 3, SITL's);
- `follow_me` (FOLLOW_TARGET, FLW_TGT_*, AUTO.FOLLOW_TARGET): the vehicle keeps behind a walking
  target at the distance and height it was given, and holds once the target is silent;
- `manual_control` in position control: the pitch stick flies along the heading, centred sticks
  stop and hold."""

import asyncio
import math

import pytest

from mavsdk_adapters import Grpc, Native, action_result, distance, wait_until

FORMS = [Native, Grpc]
EARTH_RADIUS = 6378137.0


def run(coro, timeout=120):
    return asyncio.run(asyncio.wait_for(coro, timeout))


def offset(home, north, east):
    lat = home[0] + math.degrees(north / EARTH_RADIUS)
    lon = home[1] + math.degrees(east / (EARTH_RADIUS * math.cos(math.radians(home[0]))))
    return lat, lon


def fly(form, vehicle, body, timeout=120):
    """Connects `form`'s client to `vehicle`, takes off, runs `body(client)`, closes."""
    async def flight():
        d = form()
        try:
            await airborne(d, vehicle)
            await body(d)
        finally:
            await d.close()

    run(flight(), timeout)


async def airborne(d, vehicle):
    await d.connect(vehicle.client_port)
    await wait_until(lambda: _healthy(d), 10, "armable")
    await d.arm()
    await d.takeoff()
    # PX4 is in HOLD before its takeoff too: wait for the height, then HOLD.
    await wait_until(lambda: _above(d, 2.0), 20, "2 m up")
    await wait_until(lambda: _mode(d, "HOLD"), 20, "HOLD after takeoff")


@pytest.mark.parametrize("form", FORMS, ids=lambda f: f.name)
def test_goto_location_flies_there_and_a_bad_position_is_denied(vehicle, form):
    async def body(d):
        home = await d.home()
        lat, lon = offset(home, 8.0, -6.0)
        await d.goto_location(lat, lon, home[2] + 5.0, 0.0)
        await wait_until(lambda: _mode(d, "HOLD"), 5, "HOLD")
        target = (8.0, -6.0, -5.0)  # NED from home
        await wait_until(lambda: _settled(d, target, 0.3), 30, f"settled within 0.3 m of {target}")
        await wait_until(lambda: _facing(d, 0.0), 10, "facing north (yaw 0)")

        # Latitude 95 deg is no position: DENIED, and the vehicle still holds where it was.
        with pytest.raises(Exception) as e:
            await d.goto_location(95.0, lon, home[2] + 5.0, 0.0)
        assert action_result(e.value) == "COMMAND_DENIED", e.value
        await asyncio.sleep(1.0)
        assert await _near(d.position_ned(), target, 0.3), await d.position_ned()

    fly(form, vehicle, body)


@pytest.mark.parametrize("form", FORMS, ids=lambda f: f.name)
def test_velocity_body_is_the_vehicles_own_forward_and_right(vehicle, form):
    async def body(d):
        heading = await d.heading()
        await d.set_velocity_body(0.0, 0.0, 0.0, 0.0)
        await d.offboard_start()
        await wait_until(lambda: _mode(d, "OFFBOARD"), 5, "OFFBOARD")
        # Each velocity in the vehicle's own axes: the NED velocity it reaches within 6 s
        # (vehicle-sim takes off facing east, PX4 SIH facing north).
        c, s = math.cos(math.radians(heading)), math.sin(math.radians(heading))
        for body, ned in [
            ((1.5, 0.0, 0.0), (1.5 * c, 1.5 * s, 0.0)),  # forward: along the heading
            ((0.0, 1.5, 0.0), (-1.5 * s, 1.5 * c, 0.0)),  # right: 90 deg clockwise of it
            ((0.0, 0.0, -1.0), (0.0, 0.0, -1.0)),  # up
        ]:
            await d.set_velocity_body(*body, 0.0)
            await wait_until(lambda: _flying(d, ned, 0.3), 6, f"heading {heading}: body {body} is NED {ned}")
        assert await _facing(d, heading, 6.0), f"the heading held (yaw rate 0): {await d.heading()}"
        await d.offboard_stop()
        await wait_until(lambda: _mode(d, "HOLD"), 5, "HOLD after offboard.stop")

    fly(form, vehicle, body)


@pytest.mark.parametrize("form", FORMS, ids=lambda f: f.name)
def test_geofence_upload_and_a_breach_holds_at_the_fence(vehicle, form):
    async def body(d):
        home = await d.home()
        corners = [offset(home, n, e) for n, e in [(-10, -10), (-10, 10), (10, 10), (10, -10)]]
        await d.upload_geofence(corners)
        await d.set_velocity_body(0.0, 0.0, 0.0, 0.0)
        await d.offboard_start()
        await wait_until(lambda: _mode(d, "OFFBOARD"), 5, "OFFBOARD")
        await d.set_velocity_body(2.0, 0.0, 0.0, 0.0)
        await wait_until(lambda: _mode(d, "HOLD"), 15, "HOLD at the fence")
        await asyncio.sleep(3.0)
        n, e, _ = await d.position_ned()
        assert max(abs(n), abs(e)) < 12.0, f"stopped at the 10 m fence: {n, e}"
        assert max(abs(n), abs(e)) > 8.0, f"by the fence, not before it: {n, e}"

    fly(form, vehicle, body)


@pytest.mark.parametrize("form", FORMS, ids=lambda f: f.name)
def test_return_to_launch_lands_at_a_closer_rally_point(vehicle, form):
    async def body(d):
        home = await d.home()
        await d.upload_rally_points([(*offset(home, 12.0, 0.0), 5.0)])
        lat, lon = offset(home, 9.0, 4.0)
        await d.goto_location(lat, lon, home[2] + 4.0, float("nan"))
        await wait_until(lambda: _settled(d, (9.0, 4.0, -4.0), 0.5), 30, "at (9, 4)")
        await d.return_to_launch()
        await wait_until(lambda: _landed(d), 60, "landed")
        n, e, _ = await d.position_ned()
        assert math.hypot(n - 12.0, e) < 1.0, f"at the rally point (12 m north), not home: {n, e}"

    fly(form, vehicle, body, timeout=150)


@pytest.mark.parametrize("form", FORMS, ids=lambda f: f.name)
def test_do_orbit_circles_the_centre_at_its_radius_and_speed(vehicle, form):
    async def body(d):
        home = await d.home()
        lat, lon = offset(home, 0.0, 6.0)
        await d.do_orbit(5.0, 2.0, True, lat, lon, home[2] + 4.0)
        await asyncio.sleep(15.0)
        angles = []
        for _ in range(12):
            n, e, dn = await d.position_ned()
            assert abs(math.hypot(n, e - 6.0) - 5.0) < 0.6, f"on the 5 m circle: {n, e}"
            assert abs(-dn - 4.0) < 0.5, f"at 4 m: {dn}"
            speed = math.hypot(*(await d.velocity_ned())[:2])
            assert abs(speed - 2.0) < 0.4, f"at 2 m/s: {speed}"
            angles.append(math.atan2(n, e - 6.0))
            await asyncio.sleep(0.5)
        turned = sum(math.remainder(b - a, math.tau) for a, b in zip(angles, angles[1:]))
        assert turned < -1.5, f"clockwise from above (negative turn, about -2.2 rad in 5.5 s): {turned}"

    fly(form, vehicle, body)


async def _landed(d):
    return await d.landed_state() == "ON_GROUND"


async def _mode(d, name):
    return await d.flight_mode() == name


async def _facing(d, yaw_deg, tol=2.0):
    e = (await d.heading() - yaw_deg) % 360.0
    return min(e, 360.0 - e) < tol


async def _healthy(d):
    return (await d.health())["is_armable"]


async def _above(d, metres):
    return -(await d.position_ned())[2] > metres


async def _flying(d, ned, tol):
    return distance(await d.velocity_ned(), ned) < tol


async def _settled(d, target, tol):
    return distance(await d.position_ned(), target) < tol and distance(await d.velocity_ned(), (0, 0, 0)) < 0.2


async def _near(value, target, tol):
    return distance(await value, target) < tol


def failure_result(error):
    """The result name (e.g. DENIED) of either form's FailureError."""
    r = getattr(error, "result", None) or getattr(error, "_result", None)
    return getattr(r, "result", r).name


@pytest.mark.parametrize("form", FORMS, ids=lambda f: f.name)
def test_failure_injection_gps_off_an_empty_battery_and_disabled(vehicle, form):
    async def body(d):
        # INT32, as PX4 types them (MAVSDK's failure plugin reads SYS_FAILURE_EN as an int).
        assert await d.get_param_int("SYS_FAILURE_EN") == 1, "PX4 SITL's default"
        assert await d.get_param_int("COM_LOW_BAT_ACT") == 3, "PX4 SITL's default"

        await d.inject_failure("SENSOR_GPS", "OFF", 0)
        await wait_until(lambda: _gps_is(d, (0, "NO_GPS")), 5, "no GPS reported")
        await d.inject_failure("SENSOR_GPS", "OK", 0)
        await wait_until(lambda: _gps_is(d, (12, "FIX_3D")), 5, "the fix back")

        # Disabled: the vehicle answers DENIED (MAVSDK may refuse first, DISABLED, from the
        # parameter it read); either way nothing is failed.
        await d.set_param_int("SYS_FAILURE_EN", 0)
        with pytest.raises(Exception) as e:
            await d.inject_failure("SENSOR_GPS", "OFF", 0)
        assert failure_result(e.value) in ("DENIED", "DISABLED"), e.value
        await asyncio.sleep(0.5)
        assert await d.gps_fix() == (12, "FIX_3D")
        await d.set_param_int("SYS_FAILURE_EN", 1)

        await d.inject_failure("SYSTEM_BATTERY", "OFF", 0)
        await wait_until(lambda: _mode(d, "LAND"), 10, "LAND on an empty battery")
        await wait_until(lambda: _landed(d), 30, "landed")

    fly(form, vehicle, body)


async def _gps_is(d, want):
    return await d.gps_fix() == want


@pytest.mark.parametrize("form", FORMS, ids=lambda f: f.name)
def test_follow_me_keeps_behind_a_walking_target(vehicle, form):
    async def body(d):
        home = await d.home()
        await d.follow_me_config(10.0, 6.0, 180.0)  # 10 m up, 6 m behind
        await d.follow_me_start()
        await wait_until(lambda: _mode(d, "FOLLOW_ME"), 5, "FOLLOW_ME")
        # A target walking north at 1.5 m/s from 5 m north of home, reported at 5 Hz.
        start = asyncio.get_running_loop().time()
        north = 5.0
        while north < 50.0:
            north = 5.0 + 1.5 * (asyncio.get_running_loop().time() - start)
            lat, lon = offset(home, north, 0.0)
            await d.follow_me_target(lat, lon, home[2], 1.5, 0.0)
            await asyncio.sleep(0.2)
        n, e, down = await d.position_ned()
        assert abs(north - n - 6.0) < 1.5, f"6 m behind the target at {north:.1f} m: {n, e}"
        assert abs(e) < 1.0 and abs(-down - 10.0) < 0.5, (n, e, down)
        await d.follow_me_stop()
        await wait_until(lambda: _mode(d, "HOLD"), 5, "HOLD after follow_me.stop")

    fly(form, vehicle, body, timeout=150)


@pytest.mark.parametrize("form", FORMS, ids=lambda f: f.name)
def test_manual_control_flies_the_sticks_in_position_control(vehicle, form):
    async def body(d):
        # The sticks stream at 10 Hz throughout, as MAVSDK's example streams them (PX4 takes
        # POSCTL only with live manual control).
        stick = {"x": 0.0}

        async def stream():
            while True:
                await d.manual_input(stick["x"], 0.0, 0.5, 0.0)
                await asyncio.sleep(0.1)

        sender = asyncio.create_task(stream())
        try:
            await asyncio.sleep(1.0)
            await d.start_position_control()
            await wait_until(lambda: _mode(d, "POSCTL"), 5, "POSCTL")
            heading = math.radians(await d.heading())
            n0, e0, _ = await d.position_ned()
            stick["x"] = 0.5  # half forward
            await asyncio.sleep(4.0)
            n1, e1, _ = await d.position_ned()
            along = (n1 - n0) * math.cos(heading) + (e1 - e0) * math.sin(heading)
            across = -(n1 - n0) * math.sin(heading) + (e1 - e0) * math.cos(heading)
            # PX4 SIH: 3.0 m along, 1.4 m across (its acceleration-based mode and estimate).
            assert along > 2.0 and abs(across) < 1.5, f"along the heading: {along:.1f} m, across {across:.1f} m"
            stick["x"] = 0.0  # centred: stop
            await asyncio.sleep(5.0)
            stopped = await d.position_ned()
            await asyncio.sleep(2.0)
            assert await _near(d.position_ned(), stopped, 0.3), "holds where it stopped"
        finally:
            sender.cancel()

    fly(form, vehicle, body)
