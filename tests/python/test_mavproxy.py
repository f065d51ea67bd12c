"""MAVProxy, driven without a terminal: it connects, names the PX4 modes, downloads the
parameters (after its MAVFTP attempt is NAKed), arms and switches mode; its .tlog reads back."""

import re
import subprocess
import sys
import time
from pathlib import Path

from pymavlink import mavutil


def mavproxy():
    return str(Path(sys.executable).with_name("mavproxy.py"))


def test_mavproxy_connects_names_modes_arms_and_switches(vehicle, tmp_path):
    tlog = tmp_path / "flight.tlog"
    proc = subprocess.Popen(
        [mavproxy(), f"--master=udpout:127.0.0.1:{vehicle.port}", f"--state-basedir={tmp_path}", f"--logfile={tlog}"],
        stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, cwd=tmp_path,
    )
    # MAVProxy 1.8.75's `mode NAME` hands pymavlink's PX4 mode tuple to set_mode and fails
    # before sending anything (with any PX4 vehicle); its `long` command sends the same
    # DO_SET_MODE a PX4 user types: base mode, main, sub.
    script = [
        (1.5, "mode"),
        (2.5, "arm throttle"),
        (2.0, "long DO_SET_MODE 81 3 0"),  # POSCTL
        (1.5, "long DO_SET_MODE 29 4 6"),  # AUTO.LAND
        (1.5, "status"),
        (0.5, "exit"),
    ]
    try:
        for wait, cmd in script:
            time.sleep(wait)
            proc.stdin.write(cmd + "\n")
            proc.stdin.flush()
        out, _ = proc.communicate(timeout=20)
    finally:
        if proc.poll() is None:
            proc.kill()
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
