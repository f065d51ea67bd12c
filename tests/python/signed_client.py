"""A pymavlink client with MAVLink 2 signing (run in its own process: signing needs pymavlink's
MAVLink 2 dialect, chosen by MAVLINK20=1 before pymavlink is imported). Arms and climbs the
vehicle on signed attitude setpoints; exits 0 on success, with the reason otherwise.

usage: signed_client.py LISTEN_PORT KEY_HEX"""

import math
import os
import sys
import time

os.environ["MAVLINK20"] = "1"
from pymavlink import mavutil  # noqa: E402

HOVER_THRUST = 0.468 * 9.81 / 11.92


def main():
    port, key = int(sys.argv[1]), bytes.fromhex(sys.argv[2])
    m = mavutil.mavlink_connection(f"udpin:127.0.0.1:{port}", source_system=255, source_component=190)
    m.setup_signing(key, sign_outgoing=True, link_id=2)
    if m.wait_heartbeat(timeout=10) is None:
        sys.exit("no signed HEARTBEAT accepted")
    if m.mav.signing.sig_count == 0:
        sys.exit("pymavlink verified no signature")
    arm = mavutil.mavlink.MAV_CMD_COMPONENT_ARM_DISARM
    m.mav.command_long_send(m.target_system, m.target_component, arm, 0, 1, 0, 0, 0, 0, 0, 0)
    ack = m.recv_match(type="COMMAND_ACK", blocking=True, timeout=3)
    if ack is None or ack.result != mavutil.mavlink.MAV_RESULT_ACCEPTED:
        sys.exit(f"arm not accepted: {ack}")
    q = [1.0, 0.0, 0.0, 0.0]
    m.mav.set_attitude_target_send(0, m.target_system, m.target_component, 0b111, q, 0, 0, 0, 0.4)
    m.set_mode("OFFBOARD")
    z, t0 = 0.0, time.time()
    while time.time() - t0 < 5.0:
        thrust = max(0.0, min(1.0, HOVER_THRUST + 0.08 * (2.0 - z)))
        m.mav.set_attitude_target_send(0, m.target_system, m.target_component, 0b111, q, 0, 0, 0, thrust)
        p = m.recv_match(type="LOCAL_POSITION_NED", blocking=True, timeout=0.05)
        if p is not None:
            z = -p.z
    if not z > 1.0:
        sys.exit(f"climbed only to {z:.2f} m")
    if m.flightmode != "OFFBOARD" or not m.motors_armed():
        sys.exit(f"mode {m.flightmode}, armed {m.motors_armed()}")
    print(f"signed pymavlink: armed, OFFBOARD, climbed to {z:.2f} m; {m.mav.signing.sig_count} signatures checked")
    # Keep the stream up while the test's strangers try their luck.
    t0 = time.time()
    while time.time() - t0 < 3.0:
        m.mav.set_attitude_target_send(0, m.target_system, m.target_component, 0b111, q, 0, 0, 0, HOVER_THRUST)
        m.recv_match(blocking=True, timeout=0.02)
    if m.flightmode != "OFFBOARD" or not m.motors_armed():
        sys.exit(f"after the strangers: mode {m.flightmode}, armed {m.motors_armed()}")
    print("still armed in OFFBOARD after the strangers")


if __name__ == "__main__":
    main()
