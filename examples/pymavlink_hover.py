#!/usr/bin/env python3
"""Hover at 2 m with pymavlink through SET_ATTITUDE_TARGET and a simple altitude loop, then land.

    cargo run --release -p vehicle-sim          # in another terminal
    python examples/pymavlink_hover.py --connect udpout:127.0.0.1:14580
"""

import argparse
import math
import sys
import time

from pymavlink import mavutil

T_MAX = 4 * 2.98e-6 * 1000.0**2  # N: 4 b w_max^2 (vehicle-sim's Table 1 airframe)
HOVER = 0.468 * 9.81 / T_MAX     # normalised thrust that carries the weight


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--connect", default="udpout:127.0.0.1:14580")
    ap.add_argument("--altitude", type=float, default=2.0, help="m")
    ap.add_argument("--seconds", type=float, default=8.0, help="hover time, s")
    a = ap.parse_args()

    m = mavutil.mavlink_connection(a.connect, source_system=255, source_component=190)
    m.mav.heartbeat_send(mavutil.mavlink.MAV_TYPE_GCS, mavutil.mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0)
    if m.wait_heartbeat(timeout=10) is None:
        sys.exit("no heartbeat")
    print(f"connected to system {m.target_system}, mode {m.flightmode}")

    def setpoint(thrust):
        q = [1.0, 0.0, 0.0, 0.0]  # level, facing north
        m.mav.set_attitude_target_send(0, m.target_system, 1, 0b111, q, 0, 0, 0, thrust)

    m.arducopter_arm()
    m.motors_armed_wait()
    setpoint(0.0)
    m.set_mode("OFFBOARD")
    z = vz = 0.0
    start = time.time()
    errors = []
    while time.time() - start < a.seconds:
        err = a.altitude + z  # NED: z = -altitude when there
        setpoint(min(max(HOVER + 0.08 * err + 0.06 * vz, 0.0), 1.0))
        p = m.recv_match(type="LOCAL_POSITION_NED", blocking=True, timeout=1.0)
        if p is None:
            sys.exit("telemetry lost")
        z, vz = p.z, p.vz
        if time.time() - start > a.seconds - 2.0:
            errors.append(abs(-z - a.altitude))
    worst = max(errors)
    print(f"hovering at {-z:.2f} m (worst error over the last 2 s: {worst:.3f} m)")
    m.set_mode("LAND")
    m.motors_disarmed_wait()
    print("landed and disarmed")
    sys.exit(0 if worst < 0.2 else 1)


if __name__ == "__main__":
    main()
