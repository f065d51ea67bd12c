"""The user examples in examples/ run, unmodified, against vehicle-sim."""

import subprocess
import sys

import pytest

from conftest import ROOT


@pytest.mark.parametrize(
    "script, how",
    [("pymavlink_hover.py", "connect"), ("mavsdk_offboard_square.py", "listen"), ("mavsdk_offboard_attitude.py", "listen"), ("mavsdk_mission.py", "listen")],
)
def test_example_runs(vehicle, script, how):
    arg = ["--connect", f"udpout:127.0.0.1:{vehicle.port}"] if how == "connect" else ["--listen", f"udpin://127.0.0.1:{vehicle.client_port}"]
    out = subprocess.run([sys.executable, str(ROOT / "examples" / script), *arg], capture_output=True, text=True, timeout=150)
    assert out.returncode == 0, f"{script}: {out.returncode}\n{out.stdout[-2000:]}\n{out.stderr[-2000:]}"
    assert "landed and disarmed" in out.stdout, out.stdout
