"""MAVProxy, driven without a terminal: it connects, names the PX4 modes, downloads the
parameters (after its MAVFTP attempt is NAKed), arms and switches mode; its .tlog reads back."""

import re

from pymavlink import mavutil

from conftest import run_mavproxy

def test_mavproxy_connects_names_modes_arms_and_switches(vehicle, tmp_path):
    tlog = tmp_path / "flight.tlog"
    script = [
        (3.0, "mode"),  # after MAVProxy has found the vehicle, even on a loaded machine
        (2.5, "arm throttle"),
        (2.0, "long DO_SET_MODE 81 3 0"),  # POSCTL
        (1.5, "long DO_SET_MODE 29 4 6"),  # AUTO.LAND
        (1.5, "status"),
        (0.5, "exit"),
    ]
    out = run_mavproxy(vehicle, tmp_path, script, extra=(f"--logfile={tlog}",))
    assert "Detected vehicle 1:1" in out, out[-2000:]
    assert "Available modes:" in out and "OFFBOARD" in out and "LOITER" in out and "TAKEOFF" in out, out[-2000:]
    received = re.search(r"Received (\d+) parameters", out)
    assert received, out[-2000:]
    assert "ARMED" in out, out[-2000:]
    assert "POSCTL>" in out and "LAND>" in out, "the prompt names the modes it switched to"
    assert "DO_SET_MODE: ACCEPTED" in out, out[-2000:]
    # The telemetry log MAVProxy wrote reads back with pymavlink.
    log = mavutil.mavlink_connection(str(tlog))
    modes = set()
    armed = False
    while True:
        m = log.recv_match(type="HEARTBEAT")
        if m is None:
            break
        if m.get_srcSystem() == 1:
            modes.add(mavutil.mode_string_v10(m))
            armed |= bool(m.base_mode & mavutil.mavlink.MAV_MODE_FLAG_SAFETY_ARMED)
    assert {"LOITER", "POSCTL", "LAND"} <= modes, modes
    assert armed
    # All of them: as many as the vehicle says it has.
    log = mavutil.mavlink_connection(str(tlog))
    p = log.recv_match(type="PARAM_VALUE")
    assert p is not None and int(received.group(1)) == p.param_count, (received.group(0), p)
