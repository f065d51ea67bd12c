"""The user examples in examples/ run, unmodified, against vehicle-sim; the MAVSDK mission at\n`--speed 1` and `--speed 10`."""

import subprocess
import sys
import time

import pytest

from conftest import ROOT


@pytest.mark.parametrize(
    "script, how",
    [("pymavlink_hover.py", "connect"), ("mavsdk_offboard_square.py", "listen"), ("mavsdk_offboard_attitude.py", "listen")],
)
def test_example_runs(vehicle, script, how):
    arg = ["--connect", f"udpout:127.0.0.1:{vehicle.port}"] if how == "connect" else ["--listen", f"udpin://127.0.0.1:{vehicle.client_port}"]
    out = subprocess.run([sys.executable, str(ROOT / "examples" / script), *arg], capture_output=True, text=True, timeout=150)
    assert out.returncode == 0, f"{script}: {out.returncode}\n{out.stdout[-2000:]}\n{out.stderr[-2000:]}"
    assert "landed and disarmed" in out.stdout, out.stdout


def _mission_wall_time(make_vehicle, speed):
    """Wall time of examples/mavsdk_mission.py against a fresh vehicle at `--speed`, client
    start-up included."""
    v = make_vehicle(extra=("--speed", str(speed)))
    t0 = time.monotonic()
    out = subprocess.run([sys.executable, str(ROOT / "examples" / "mavsdk_mission.py"), "--listen",
                          f"udpin://127.0.0.1:{v.client_port}"], capture_output=True, text=True, timeout=150)
    wall = time.monotonic() - t0
    assert out.returncode == 0, f"--speed {speed}: {out.returncode}\n{out.stdout[-2000:]}\n{out.stderr[-2000:]}"
    assert "landed and disarmed" in out.stdout, out.stdout
    assert v.stop() == 0, v.log()[-2000:]
    return wall


def test_the_mavsdk_mission_example_at_speed_ten_finishes_six_times_sooner(make_vehicle):
    slow = _mission_wall_time(make_vehicle, 1)
    fast = _mission_wall_time(make_vehicle, 10)
    print(f"mavsdk_mission.py: {slow:.1f} s at --speed 1, {fast:.1f} s at --speed 10 ({slow / fast:.1f}x)")
    assert slow / fast >= 6.0, (slow, fast)
