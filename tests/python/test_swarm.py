"""A swarm in one process: `vehicle-sim --count 10` hosts instances 0..9, each its own socket,
system id and stream target; MAVSDK and pymavlink fly two of them at the same time, exactly as
they would fly single vehicles, and the other eight stay on the ground."""

import asyncio
import subprocess
import threading
import time

from pymavlink import mavutil

from conftest import binary, free_udp_run, stop_process
from mavsdk_adapters import Native, wait_until

COUNT = 10


def _pymavlink_takeoff(port, sysid, result):
    """A pymavlink script of its own: arm, TAKEOFF (to MIS_TAKEOFF_ALT), report the altitude it
    saw."""
    try:
        m = mavutil.mavlink_connection(f"udpin:127.0.0.1:{port}", source_system=246, source_component=190)
        hb = m.wait_heartbeat(timeout=10)
        assert hb is not None and m.target_system == sysid, (hb, m.target_system)
        mav = mavutil.mavlink
        m.mav.command_long_send(sysid, 1, mav.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0)
        ack = m.recv_match(type="COMMAND_ACK", blocking=True, timeout=5)
        assert ack is not None and ack.result == mav.MAV_RESULT_ACCEPTED, ack
        m.mav.command_long_send(sysid, 1, mav.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 0, float("nan"))
        ack = m.recv_match(type="COMMAND_ACK", blocking=True, timeout=5)
        assert ack is not None and ack.result == mav.MAV_RESULT_ACCEPTED, ack
        deadline = time.time() + 20
        best = 0.0
        while time.time() < deadline and best < 2.0:
            p = m.recv_match(type="LOCAL_POSITION_NED", blocking=True, timeout=1)
            if p is not None and p.get_srcSystem() == sysid:
                best = max(best, -p.z)
        result["altitude"] = best
        m.close()
    except Exception as e:  # reported by the test
        result["error"] = repr(e)


def test_ten_vehicles_in_one_process_two_flown_at_once_by_real_clients(tmp_path):
    base = free_udp_run(COUNT)
    remote_base = free_udp_run(COUNT)
    log = open(tmp_path / "swarm.log", "w")
    proc = subprocess.Popen(
        [str(binary("vehicle-sim")), "--count", str(COUNT), "--bind", f"127.0.0.1:{base}",
         "--no-default-remotes", "--remote-base-port", str(remote_base), "--data-dir", "none"],
        stdout=subprocess.DEVNULL, stderr=log,
    )
    try:
        time.sleep(0.5)
        assert proc.poll() is None, (tmp_path / "swarm.log").read_text()
        flown_by_pymavlink = 7
        result = {}
        t = threading.Thread(target=_pymavlink_takeoff,
                             args=(remote_base + flown_by_pymavlink, flown_by_pymavlink + 1, result))
        t.start()

        async def mavsdk_flies_vehicle_3():
            d = Native()
            await d.connect(remote_base + 3)
            try:
                assert await d.system_id() == 4
                await wait_until(lambda: _eq(d.landed_state(), "ON_GROUND"), 10, "on the ground")
                await d.arm()
                await d.set_position_ned(0.0, 0.0, -2.0, 90.0)
                await d.offboard_start()
                await wait_until(lambda: _eq(d.flight_mode(), "OFFBOARD"), 5, "OFFBOARD")
                await wait_until(lambda: _near_z(d.position_ned(), -2.0, 0.2), 20, "2 m up")
                await d.offboard_stop()
            finally:
                await d.close()

        asyncio.run(asyncio.wait_for(mavsdk_flies_vehicle_3(), 90))
        t.join(timeout=40)
        assert "error" not in result, result
        assert result.get("altitude", 0.0) >= 2.0, result

        # Every vehicle answers on its own port as its own system; only 3 and 7 are flying.
        for k in range(COUNT):
            m = mavutil.mavlink_connection(f"udpout:127.0.0.1:{base + k}", source_system=250)
            m.mav.heartbeat_send(6, 8, 0, 0, 0)
            deadline = time.time() + 5
            armed = None
            while time.time() < deadline:
                hb = m.recv_match(type="HEARTBEAT", blocking=True, timeout=1)
                if hb is not None and hb.get_srcSystem() == k + 1:
                    armed = bool(hb.base_mode & mavutil.mavlink.MAV_MODE_FLAG_SAFETY_ARMED)
                    break
            m.close()
            assert armed is not None, f"instance {k} answered as system {k + 1}"
            assert armed == (k in (3, flown_by_pymavlink)), f"instance {k} armed: {armed}"
    finally:
        code = stop_process(proc)
        log.close()
    assert code == 0, (tmp_path / "swarm.log").read_text()[-3000:]


def test_a_clash_past_instance_forty_is_refused_with_the_fix_named():
    out = subprocess.run([str(binary("vehicle-sim")), "--count", "41"], capture_output=True, text=True, timeout=20)
    assert out.returncode != 0
    assert "instance 40" in out.stderr and "--remote-base-port" in out.stderr, out.stderr


async def _eq(value, expect):
    return (await value) == expect


async def _near_z(value, z, tol):
    p = await value
    return abs(p[2] - z) < tol
