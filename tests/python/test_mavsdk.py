"""MAVSDK-Python in both forms flies vehicle-sim: discovery, telemetry that agrees with the
vehicle, arm, offboard attitude then position, offboard stop (HOLD), land, takeoff."""

import asyncio
import math

import pytest
from pymavlink import mavutil

from mavsdk_adapters import Grpc, Native, distance, wait_until

FORMS = [Native, Grpc]


def run(coro, timeout=120):
    return asyncio.run(asyncio.wait_for(coro, timeout))


@pytest.mark.parametrize("form", FORMS, ids=lambda f: f.name)
def test_mavsdk_flies_vehicle_sim(vehicle, form):
    async def flight():
        d = form()
        await d.connect(vehicle.client_port)
        try:
            # Telemetry agrees with the vehicle: disarmed, HOLD (AUTO.LOITER), on the ground at home.
            assert await wait_until(lambda: _eq(d.armed(), False), 5, "disarmed")
            assert await wait_until(lambda: _eq(d.flight_mode(), "HOLD"), 5, "HOLD")
            assert await wait_until(lambda: _eq(d.landed_state(), "ON_GROUND"), 5, "on the ground")
            health = await wait_until(lambda: _all_ok(d.health()), 5, "healthy")
            assert all(health.values()), health
            p = await wait_until(lambda: _finite(d.position_ned()), 5, "a position")
            assert distance(p, (0, 0, 0)) < 1e-3
            att = await wait_until(lambda: _finite(d.attitude_euler()), 5, "an attitude")
            assert abs(att[0]) < 0.1 and abs(att[1]) < 0.1 and abs(att[2] - 90.0) < 0.5, f"level, facing east: {att}"

            await d.arm()
            await wait_until(lambda: _eq(d.armed(), True), 5, "armed")

            # Offboard attitude: a setpoint first, then start; it climbs.
            await d.set_attitude(0.0, 0.0, 90.0, 0.5)
            await d.offboard_start()
            await wait_until(lambda: _eq(d.flight_mode(), "OFFBOARD"), 5, "OFFBOARD")
            await asyncio.sleep(1.5)
            p = await d.position_ned()
            assert p[2] < -1.0, f"climbed: {p}"
            assert await d.landed_state() == "IN_AIR"

            # Offboard position: reach a point within 0.3 m.
            target = (2.0, -1.0, -3.0)
            await d.set_position_ned(*target, 90.0)
            await wait_until(lambda: _near(d.position_ned(), target, 0.3), 20, f"within 0.3 m of {target}")

            await d.offboard_stop()
            await wait_until(lambda: _eq(d.flight_mode(), "HOLD"), 5, "HOLD after offboard.stop")

            await d.land()
            await wait_until(lambda: _eq(d.flight_mode(), "LAND"), 5, "LAND")
            await wait_until(lambda: _eq(d.landed_state(), "ON_GROUND"), 20, "landed")
            await wait_until(lambda: _eq(d.armed(), False), 10, "disarmed after landing")

            # Takeoff: arm, takeoff, climbs to MIS_TAKEOFF_ALT (2.5 m) and holds.
            await d.arm()
            await d.takeoff()
            await wait_until(lambda: _eq(d.flight_mode(), "HOLD"), 15, "HOLD after takeoff")
            p = await d.position_ned()
            assert abs(-p[2] - 2.5) < 0.2, f"takeoff altitude: {p}"
        finally:
            await d.close()

    run(flight())


async def _eq(value, expect):
    return (await value) == expect


async def _all_ok(health):
    h = await health
    return h if all(h.values()) else None


async def _finite(value):
    v = await value
    return v if all(math.isfinite(x) for x in v) else None


async def _near(value, target, tol):
    return distance(await value, target) < tol


def test_mavsdk_sees_the_messages_px4_sends(vehicle):
    """What MAVSDK relies on, checked on the wire: HOME_POSITION, SYS_STATUS health bits,
    AUTOPILOT_VERSION on request, an ACK for every interval request."""
    m = mavutil.mavlink_connection(f"udpin:127.0.0.1:{vehicle.client_port}", source_system=245, source_component=190)
    assert m.wait_heartbeat(timeout=10)
    home = m.recv_match(type="HOME_POSITION", blocking=True, timeout=5)
    assert home is not None and home.latitude == 473977420
    s = m.recv_match(type="SYS_STATUS", blocking=True, timeout=5)
    need = mavutil.mavlink.MAV_SYS_STATUS_SENSOR_3D_GYRO | mavutil.mavlink.MAV_SYS_STATUS_PREARM_CHECK | mavutil.mavlink.MAV_SYS_STATUS_SENSOR_GPS
    assert s.onboard_control_sensors_health & need == need
    for msg_id in (331, 32, 30, 24, 231):  # the last is not produced: DENIED, still an ACK
        m.mav.command_long_send(1, 1, mavutil.mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, 0, msg_id, 20000, 0, 0, 0, 0, 0)
        ack = m.recv_match(type="COMMAND_ACK", blocking=True, timeout=3)
        assert ack is not None and ack.command == mavutil.mavlink.MAV_CMD_SET_MESSAGE_INTERVAL
    m.mav.command_long_send(1, 1, mavutil.mavlink.MAV_CMD_REQUEST_MESSAGE, 0, 148, 0, 0, 0, 0, 0, 0)
    av = m.recv_match(type="AUTOPILOT_VERSION", blocking=True, timeout=3)
    assert av is not None and av.capabilities & mavutil.mavlink.MAV_PROTOCOL_CAPABILITY_MAVLINK2
