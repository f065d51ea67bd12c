"""MAVLink 2 signing against the real vehicle-sim binary with pymavlink's own signing
(`setup_signing`, in `signed_client.py`): a signed client arms and flies; an unsigned client
(this process's pymavlink, MAVLink 1 until it hears MAVLink 2) is ignored: its force-disarm is
neither answered nor obeyed. (A wrong key is tested in Rust, tests/tests/hostile.rs.)"""

import os
import subprocess
import sys
import time
from pathlib import Path

from pymavlink import mavutil

from conftest import Vehicle, binary

KEY = "3b7e151628aed2a6abf7158809cf4f3c762e7160f38b4da56a784d9045190cfe"


def test_pymavlink_signed_arms_and_flies_and_the_unsigned_are_ignored(tmp_path):
    key_file = tmp_path / "key.hex"
    key_file.write_text(KEY + "\n")
    v = Vehicle(tmp_path, extra=("--signing-key", str(key_file)))
    client = Path(__file__).with_name("signed_client.py")
    try:
        proc = subprocess.Popen(
            [sys.executable, str(client), str(v.client_port), KEY],
            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
        )
        time.sleep(9.0)  # armed, OFFBOARD, climbed; now the strangers
        arm = mavutil.mavlink.MAV_CMD_COMPONENT_ARM_DISARM
        for name in ("unsigned",):
            s = mavutil.mavlink_connection(f"udpout:127.0.0.1:{v.port}", source_system=254, source_component=190)
            s.mav.heartbeat_send(mavutil.mavlink.MAV_TYPE_GCS, mavutil.mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0)
            s.mav.command_long_send(v.system_id, 1, arm, 0, 0, 21196, 0, 0, 0, 0, 0)  # force disarm
            ack = s.recv_match(type="COMMAND_ACK", blocking=True, timeout=1.0)
            assert ack is None, f"the {name} stranger was answered: {ack}"
            s.close()
        out, _ = proc.communicate(timeout=30)
        assert proc.returncode == 0, out + v.log()[-2000:]
        assert "still armed in OFFBOARD after the strangers" in out, out
        assert "Signing: rejected" in v.log(), "the vehicle counted and reported the rejections"
    finally:
        if proc.poll() is None:
            proc.kill()
        v.stop()


def test_pymavlink_rejects_none_of_a_signed_flights_frames(tmp_path):
    """vehicle-sim and offboard, both signed, fly 5 s in lockstep; every frame each recorded
    (what it sent and what it took in) passes pymavlink's own signature check."""
    key_file = tmp_path / "key.hex"
    key_file.write_text(KEY + "\n")
    vtlog, otlog = tmp_path / "vehicle.tlog", tmp_path / "offboard.tlog"
    v = Vehicle(tmp_path, extra=("--lockstep", "--signing-key", str(key_file), "--tlog", str(vtlog)))
    try:
        r = subprocess.run(
            [str(binary("offboard")), "fly", "--connect", f"udpout:127.0.0.1:{v.port}", "--lockstep",
             "--duration", "5", "--signing-key", str(key_file), "--tlog", str(otlog)],
            capture_output=True, text=True, timeout=120,
        )
        assert r.returncode == 0, r.stderr[-2000:]
        assert "signing: rejected" not in r.stderr, r.stderr[-2000:]
    finally:
        assert v.stop() == 0, v.log_path.read_text()[-2000:]
    log = v.log_path.read_text()
    assert "Signing: rejected" not in log, log[-2000:]
    check = Path(__file__).with_name("check_signatures.py")
    out = subprocess.run([sys.executable, str(check), KEY, str(vtlog), str(otlog)],
                         capture_output=True, text=True, timeout=120)
    print(out.stdout)
    assert out.returncode == 0, out.stdout + out.stderr
    # Thousands of frames from each side, each side's tlog holding both.
    for line in out.stdout.splitlines():
        assert "rejected {}" in line, line
