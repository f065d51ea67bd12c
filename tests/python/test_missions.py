"""Missions, return to launch, GPS and battery as PX4 users reach them: MAVSDK in both forms
uploads, downloads and flies a 4-waypoint mission to the end and returns to launch; pymavlink
uploads and downloads one with the raw mission protocol; MAVProxy loads a QGC WPL 110 file."""

import asyncio
import math

import pytest
from pymavlink import mavutil

from conftest import run_mavproxy
from mavsdk_adapters import Grpc, Native, distance, wait_until

HOME = (47.397742, 8.545594, 488.0)  # vehicle-sim's default home (PX4 SITL's)
EARTH_RADIUS = 6378137.0


def geodetic(north, east):
    """Latitude and longitude (deg) `north`, `east` m from home (flat Earth, as the vehicle)."""
    lat = HOME[0] + math.degrees(north / EARTH_RADIUS)
    lon = HOME[1] + math.degrees(east / (EARTH_RADIUS * math.cos(math.radians(HOME[0]))))
    return lat, lon


SQUARE = [(4.0, 0.0), (4.0, 4.0), (0.0, 4.0), (0.0, 0.0)]


def run(coro, timeout=150):
    return asyncio.run(asyncio.wait_for(coro, timeout))


async def _eq(value, expect):
    return (await value) == expect


async def _when(value, ok):
    v = await value
    return v if ok(v) else None


@pytest.mark.parametrize("form", [Native, Grpc], ids=lambda f: f.name)
def test_mavsdk_flies_a_mission_to_the_end_and_returns_to_launch(vehicle, form):
    async def flight():
        d = form()
        await d.connect(vehicle.client_port)
        try:
            # What a ground station checks before a mission: GPS, battery, health.
            sats, fix = await wait_until(lambda: _when(d.gps_info(), lambda g: g[1] == "FIX_3D"), 10, "a 3D fix")
            assert sats >= 6, sats
            volts, percent = await wait_until(lambda: _when(d.battery(), lambda b: b[0] > 0), 10, "battery")
            assert 11.0 < volts < 12.7 and 90.0 < percent <= 100.0, (volts, percent)
            # The health snapshot fills as SYS_STATUS and HOME_POSITION arrive: wait for it as a
            # ground station does rather than reading the first (all-false) value.
            await wait_until(lambda: _when(d.health(), lambda h: h["is_global_position_ok"] and h["is_home_position_ok"]), 10, "global position and home ok")

            points = [(*geodetic(n, e), 3.0) for n, e in SQUARE]
            await d.upload_mission(points, speed=3.0)
            back = await d.download_mission()
            assert len(back) == 4, back
            for (lat, lon, alt), (blat, blon, balt) in zip(points, back):
                assert abs(lat - blat) < 1e-6 and abs(lon - blon) < 1e-6 and abs(alt - balt) < 1e-3

            await d.set_rtl_altitude(5.0)
            await d.arm()
            await d.start_mission()
            await wait_until(lambda: _eq(d.flight_mode(), "MISSION"), 5, "MISSION")
            await wait_until(d.mission_finished, 60, "mission finished")
            current, total = await d.mission_progress()
            assert total == 4 and current >= 3, (current, total)

            await d.return_to_launch()
            await wait_until(lambda: _eq(d.flight_mode(), "RETURN_TO_LAUNCH"), 5, "RTL")
            await wait_until(lambda: _eq(d.landed_state(), "ON_GROUND"), 40, "landed")
            await wait_until(lambda: _eq(d.armed(), False), 10, "disarmed")
            p = await d.position_ned()
            assert distance(p[:2], (0.0, 0.0)) < 1.0, f"home: {p}"
        finally:
            await d.close()

    run(flight())


def _connect(vehicle):
    m = mavutil.mavlink_connection(f"udpin:127.0.0.1:{vehicle.client_port}", source_system=245, source_component=190)
    assert m.wait_heartbeat(timeout=10)
    return m


def test_pymavlink_uploads_and_downloads_with_the_raw_protocol(vehicle):
    m = _connect(vehicle)
    mav = mavutil.mavlink
    items = [(mav.MAV_CMD_NAV_TAKEOFF, *geodetic(0, 0), 3.0)] + [
        (mav.MAV_CMD_NAV_WAYPOINT, *geodetic(n, e), 3.0) for n, e in SQUARE
    ]
    m.mav.mission_count_send(1, 1, len(items), mav.MAV_MISSION_TYPE_MISSION)
    while True:
        r = m.recv_match(type=["MISSION_REQUEST_INT", "MISSION_ACK"], blocking=True, timeout=3)
        assert r is not None, "the vehicle answers every step"
        if r.get_type() == "MISSION_ACK":
            assert r.type == mav.MAV_MISSION_ACCEPTED, r
            break
        assert (r.target_system, r.target_component) == (245, 190), "addressed to us"
        cmd, lat, lon, alt = items[r.seq]
        m.mav.mission_item_int_send(1, 1, r.seq, mav.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, cmd, 0, 1,
                                    0, 0.5, 0, float("nan"), int(lat * 1e7), int(lon * 1e7), alt,
                                    mav.MAV_MISSION_TYPE_MISSION)
    # Download: the same items come back.
    m.mav.mission_request_list_send(1, 1, mav.MAV_MISSION_TYPE_MISSION)
    count = m.recv_match(type="MISSION_COUNT", blocking=True, timeout=3)
    assert count is not None and count.count == len(items)
    for seq, (cmd, lat, lon, alt) in enumerate(items):
        m.mav.mission_request_int_send(1, 1, seq, mav.MAV_MISSION_TYPE_MISSION)
        it = m.recv_match(type="MISSION_ITEM_INT", blocking=True, timeout=3)
        assert it is not None and it.seq == seq and it.command == cmd
        assert (it.x, it.y) == (int(lat * 1e7), int(lon * 1e7)) and abs(it.z - alt) < 1e-6
    m.mav.mission_ack_send(1, 1, mav.MAV_MISSION_ACCEPTED, mav.MAV_MISSION_TYPE_MISSION)
    # A bad item (latitude 95) is refused and the mission stays.
    m.mav.mission_count_send(1, 1, 1, mav.MAV_MISSION_TYPE_MISSION)
    assert m.recv_match(type="MISSION_REQUEST_INT", blocking=True, timeout=3) is not None
    m.mav.mission_item_int_send(1, 1, 0, mav.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, mav.MAV_CMD_NAV_WAYPOINT,
                                0, 1, 0, 0, 0, 0, 950000000, 0, 3.0, mav.MAV_MISSION_TYPE_MISSION)
    ack = m.recv_match(type="MISSION_ACK", blocking=True, timeout=3)
    assert ack is not None and ack.type == mav.MAV_MISSION_INVALID_PARAM5_X, ack
    m.mav.mission_request_list_send(1, 1, mav.MAV_MISSION_TYPE_MISSION)
    count = m.recv_match(type="MISSION_COUNT", blocking=True, timeout=3)
    assert count.count == len(items), "the previous mission stayed"
    m.mav.mission_ack_send(1, 1, mav.MAV_MISSION_ACCEPTED, mav.MAV_MISSION_TYPE_MISSION)
    # Clear: ACCEPTED, then nothing to download.
    m.mav.mission_clear_all_send(1, 1, mav.MAV_MISSION_TYPE_MISSION)
    ack = m.recv_match(type="MISSION_ACK", blocking=True, timeout=3)
    assert ack is not None and ack.type == mav.MAV_MISSION_ACCEPTED
    m.mav.mission_request_list_send(1, 1, mav.MAV_MISSION_TYPE_MISSION)
    count = m.recv_match(type="MISSION_COUNT", blocking=True, timeout=3)
    assert count.count == 0


def test_legacy_mission_item_uploads_downloads_and_a_bad_one_is_refused_at_once(vehicle):
    """DroneKit's and older scripts' mission protocol: the float MISSION_ITEM in answer to a
    request, and MISSION_REQUEST for a download. PX4 answers in the same kind."""
    m = _connect(vehicle)
    mav = mavutil.mavlink
    items = [(mav.MAV_CMD_NAV_WAYPOINT, *geodetic(n, e), 3.0) for n, e in SQUARE]
    m.mav.mission_count_send(1, 1, len(items), mav.MAV_MISSION_TYPE_MISSION)
    kinds = []
    while True:
        r = m.recv_match(type=["MISSION_REQUEST", "MISSION_REQUEST_INT", "MISSION_ACK"], blocking=True, timeout=3)
        assert r is not None, "the vehicle answers every step"
        if r.get_type() == "MISSION_ACK":
            assert r.type == mav.MAV_MISSION_ACCEPTED, r
            break
        kinds.append(r.get_type())
        cmd, lat, lon, alt = items[r.seq]
        m.mav.mission_item_send(1, 1, r.seq, mav.MAV_FRAME_GLOBAL_RELATIVE_ALT, cmd, 0, 1, 0, 0.5, 0,
                                float("nan"), lat, lon, alt, mav.MAV_MISSION_TYPE_MISSION)
    assert kinds == ["MISSION_REQUEST_INT"] + ["MISSION_REQUEST"] * 3, f"answered in its own kind: {kinds}"
    # Download with MISSION_REQUEST: MISSION_ITEM in degrees (an f32: within its 3.8e-6 deg step at 47 deg, 0.4 m).
    m.mav.mission_request_list_send(1, 1, mav.MAV_MISSION_TYPE_MISSION)
    count = m.recv_match(type="MISSION_COUNT", blocking=True, timeout=3)
    assert count is not None and count.count == len(items)
    for seq, (cmd, lat, lon, alt) in enumerate(items):
        m.mav.mission_request_send(1, 1, seq, mav.MAV_MISSION_TYPE_MISSION)
        it = m.recv_match(type="MISSION_ITEM", blocking=True, timeout=3)
        assert it is not None and it.seq == seq and it.command == cmd, it
        assert abs(it.x - lat) < 4e-6 and abs(it.y - lon) < 4e-6 and abs(it.z - alt) < 1e-6, it
    m.mav.mission_ack_send(1, 1, mav.MAV_MISSION_ACCEPTED, mav.MAV_MISSION_TYPE_MISSION)
    # A NaN latitude: the MISSION_ACK error comes at once (not a retry loop), the mission stays.
    m.mav.mission_count_send(1, 1, 2, mav.MAV_MISSION_TYPE_MISSION)
    assert m.recv_match(type=["MISSION_REQUEST", "MISSION_REQUEST_INT"], blocking=True, timeout=3) is not None
    m.mav.mission_item_send(1, 1, 0, mav.MAV_FRAME_GLOBAL_RELATIVE_ALT, mav.MAV_CMD_NAV_WAYPOINT, 0, 1,
                            0, 0.5, 0, 0, float("nan"), HOME[1], 3.0, mav.MAV_MISSION_TYPE_MISSION)
    ack = m.recv_match(type="MISSION_ACK", blocking=True, timeout=0.5)
    assert ack is not None and ack.type == mav.MAV_MISSION_INVALID_PARAM5_X, ack
    m.mav.mission_request_list_send(1, 1, mav.MAV_MISSION_TYPE_MISSION)
    count = m.recv_match(type="MISSION_COUNT", blocking=True, timeout=3)
    assert count.count == len(items), "the previous mission stayed"
    m.mav.mission_ack_send(1, 1, mav.MAV_MISSION_ACCEPTED, mav.MAV_MISSION_TYPE_MISSION)


def test_mavproxy_wp_load_of_a_qgc_wpl_file(vehicle, tmp_path):
    rows = ["QGC WPL 110", f"0\t1\t0\t16\t0\t0\t0\t0\t{HOME[0]:.7f}\t{HOME[1]:.7f}\t{HOME[2]}\t1",
            f"1\t0\t3\t22\t0\t0\t0\t0\t{HOME[0]:.7f}\t{HOME[1]:.7f}\t3.0\t1"]
    for i, (n, e) in enumerate(SQUARE[:3]):
        lat, lon = geodetic(n, e)
        rows.append(f"{i + 2}\t0\t3\t16\t0\t0.5\t0\t0\t{lat:.7f}\t{lon:.7f}\t3.0\t1")
    plan = tmp_path / "square.waypoints"
    plan.write_text("\n".join(rows) + "\n")
    out = run_mavproxy(vehicle, tmp_path, [(3.0, f"wp load {plan}"), (3.0, "wp list"), (3.0, "exit")])
    assert "Sent all 5 waypoints" in out, out[-2000:]
    assert "MISSION_ACK: TYPE_MISSION: ACCEPTED" in out, out[-2000:]
    assert "Saved 5 waypoints" in out, "wp list downloaded all five: " + out[-2000:]
    m = _connect(vehicle)
    m.mav.mission_request_list_send(1, 1, mavutil.mavlink.MAV_MISSION_TYPE_MISSION)
    count = m.recv_match(type="MISSION_COUNT", blocking=True, timeout=3)
    assert count is not None and count.count == 5
