"""pymavlink against the real vehicle-sim binary: discovery, PX4 mode names, parameters,
arming, hover through SET_ATTITUDE_TARGET and HIL_ACTUATOR_CONTROLS, rates, MAVLink 2."""

import math
import time

from pymavlink import mavutil

HOVER_THRUST = 0.468 * 9.81 / 11.92  # m g / T_max
HOVER_W = math.sqrt(0.468 * 9.81 / (4 * 2.98e-6)) / 1000.0  # w_hover / w_max


def connect(vehicle, how="udpin"):
    if how == "udpin":
        # The vehicle streams to client_port; pymavlink answers whoever it heard.
        m = mavutil.mavlink_connection(f"udpin:127.0.0.1:{vehicle.client_port}", source_system=255, source_component=190)
    else:
        m = mavutil.mavlink_connection(f"udpout:127.0.0.1:{vehicle.port}", source_system=255, source_component=190)
        m.mav.heartbeat_send(mavutil.mavlink.MAV_TYPE_GCS, mavutil.mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0)
    hb = m.wait_heartbeat(timeout=10)
    assert hb is not None, "no HEARTBEAT within 10 s"
    if how != "udpin":
        # A GCS keeps its 1 Hz HEARTBEAT: a source of one datagram gets only the greeting (no
        # amplifier of spoofed sources); streams follow its second datagram.
        m.mav.heartbeat_send(mavutil.mavlink.MAV_TYPE_GCS, mavutil.mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0)
    return m, hb


def recv(m, kind, timeout=3.0, cond=lambda msg: True):
    deadline = time.time() + timeout
    while time.time() < deadline:
        msg = m.recv_match(type=kind, blocking=True, timeout=max(0.01, deadline - time.time()))
        if msg is not None and cond(msg):
            return msg
    raise AssertionError(f"no {kind} within {timeout} s")


def wait_mode(m, name, timeout=5.0):
    deadline = time.time() + timeout
    while time.time() < deadline:
        recv(m, "HEARTBEAT", timeout=deadline - time.time() + 0.1)
        if m.flightmode == name:
            return
    raise AssertionError(f"mode {m.flightmode}, expected {name}")


def attitude_q(roll=0.0, pitch=0.0, yaw=0.0):
    cr, sr = math.cos(roll / 2), math.sin(roll / 2)
    cp, sp = math.cos(pitch / 2), math.sin(pitch / 2)
    cy, sy = math.cos(yaw / 2), math.sin(yaw / 2)
    return [cr * cp * cy + sr * sp * sy, sr * cp * cy - cr * sp * sy, cr * sp * cy + sr * cp * sy, cr * cp * sy - sr * sp * cy]


def send_attitude(m, thrust, q=None):
    ignore_rates = 0b111
    m.mav.set_attitude_target_send(0, m.target_system, m.target_component, ignore_rates, q or attitude_q(), 0, 0, 0, thrust)


def test_discovery_heartbeat_fields_and_mavlink2(vehicle):
    for how in ("udpin", "udpout"):
        m, hb = connect(vehicle, how)
        assert hb.type == mavutil.mavlink.MAV_TYPE_QUADROTOR
        assert hb.autopilot == mavutil.mavlink.MAV_AUTOPILOT_PX4
        assert hb.base_mode & mavutil.mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
        assert m.target_system == 1
        assert hb.get_srcSystem() == 1 and hb.get_srcComponent() == 1
        assert m.mavlink20(), "pymavlink switched to MAVLink 2 on the vehicle's frames"
        msg = recv(m, "ATTITUDE")
        assert msg.get_msgbuf()[0] == 0xFD, "MAVLink 2 start byte"
        m.close()


def test_px4_mode_names_agree(vehicle):
    m, _ = connect(vehicle)
    assert m.flightmode == "LOITER"
    mapping = m.mode_mapping()
    for name in ("OFFBOARD", "LOITER", "LAND", "TAKEOFF", "POSCTL"):
        assert name in mapping, name
    m.set_mode("POSCTL")
    ack = recv(m, "COMMAND_ACK", cond=lambda a: a.command == mavutil.mavlink.MAV_CMD_DO_SET_MODE)
    assert ack.result == mavutil.mavlink.MAV_RESULT_ACCEPTED
    wait_mode(m, "POSCTL")
    m.set_mode("LAND")
    wait_mode(m, "LAND")
    m.set_mode("LOITER")
    wait_mode(m, "LOITER")
    # OFFBOARD without a setpoint stream is refused, with a reason.
    m.set_mode("OFFBOARD")
    ack = recv(m, "COMMAND_ACK", cond=lambda a: a.command == mavutil.mavlink.MAV_CMD_DO_SET_MODE)
    assert ack.result == mavutil.mavlink.MAV_RESULT_TEMPORARILY_REJECTED
    text = recv(m, "STATUSTEXT")
    assert "OFFBOARD" in text.text


def test_parameters_listed_and_set(vehicle):
    m, _ = connect(vehicle)
    m.param_fetch_all()
    seen = {}
    count = None
    deadline = time.time() + 10
    while time.time() < deadline and (count is None or len(seen) < count):
        p = recv(m, "PARAM_VALUE", timeout=deadline - time.time())
        seen[p.param_index] = (p.param_id, p.param_value)
        count = p.param_count
    assert count and len(seen) == count and sorted(seen) == list(range(count))
    names = {n for n, _ in seen.values()}
    assert {"SIM_MASS", "SIM_KF", "COM_OF_LOSS_T", "MC_ROLL_P", "MPC_XY_P"} <= names
    m.param_set_send("COM_OF_LOSS_T", 0.5)
    p = recv(m, "PARAM_VALUE", cond=lambda p: p.param_id == "COM_OF_LOSS_T")
    assert abs(p.param_value - 0.5) < 1e-6
    m.param_set_send("COM_OF_LOSS_T", float("nan"))
    p = recv(m, "PARAM_VALUE", cond=lambda p: p.param_id == "COM_OF_LOSS_T")
    assert abs(p.param_value - 0.5) < 1e-6, "refused; the old value echoed"


def test_arm_and_disarm(vehicle):
    m, _ = connect(vehicle)
    m.arducopter_arm()
    ack = recv(m, "COMMAND_ACK", cond=lambda a: a.command == mavutil.mavlink.MAV_CMD_COMPONENT_ARM_DISARM)
    assert ack.result == mavutil.mavlink.MAV_RESULT_ACCEPTED
    m.motors_armed_wait()
    m.arducopter_disarm()
    ack = recv(m, "COMMAND_ACK", cond=lambda a: a.command == mavutil.mavlink.MAV_CMD_COMPONENT_ARM_DISARM)
    assert ack.result == mavutil.mavlink.MAV_RESULT_ACCEPTED
    m.motors_disarmed_wait()


def test_hover_through_set_attitude_target(vehicle):
    m, _ = connect(vehicle)
    m.arducopter_arm()
    m.motors_armed_wait()
    send_attitude(m, 0.4)
    m.set_mode("OFFBOARD")
    recv(m, "COMMAND_ACK", cond=lambda a: a.command == mavutil.mavlink.MAV_CMD_DO_SET_MODE and a.result == 0)
    z, vz = 0.0, 0.0
    worst = 0.0
    start = time.time()
    while time.time() - start < 10.0:
        err = 2.0 + z  # NED z: -2 is 2 m up
        send_attitude(m, min(max(HOVER_THRUST + 0.08 * err + 0.06 * vz, 0.0), 1.0))
        p = recv(m, "LOCAL_POSITION_NED", timeout=1.0)
        z, vz = p.z, p.vz
        if time.time() - start > 7.0:
            worst = max(worst, abs(-z - 2.0))
    assert worst < 0.2, f"altitude error {worst} m"
    assert m.flightmode == "OFFBOARD"


def test_hover_through_hil_actuator_controls(vehicle):
    m, _ = connect(vehicle)
    m.arducopter_arm()
    m.motors_armed_wait()
    m.mav.command_long_send(1, 1, mavutil.mavlink.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 0, float("nan"))
    recv(m, "COMMAND_ACK", cond=lambda a: a.command == mavutil.mavlink.MAV_CMD_NAV_TAKEOFF and a.result == 0)
    wait_mode(m, "LOITER", timeout=10)
    time.sleep(1.0)
    controls = [HOVER_W] * 4 + [0.0] * 12
    m.mav.hil_actuator_controls_send(0, controls, 0, 0)
    m.set_mode("OFFBOARD")
    zs = []
    start = time.time()
    while time.time() - start < 3.0:
        m.mav.hil_actuator_controls_send(0, controls, 0, 0)
        p = recv(m, "LOCAL_POSITION_NED", timeout=1.0)
        if time.time() - start > 1.0:
            zs.append(p.z)
    assert m.flightmode == "OFFBOARD"
    assert zs[-1] < -2.0, "still up"
    assert abs(zs[-1] - zs[0]) < 0.15, f"altitude change {zs[-1] - zs[0]} m over 2 s"


def test_telemetry_rates_as_in_the_contract(vehicle):
    m, _ = connect(vehicle)
    # Counted over the vehicle's own time (from the first ODOMETRY to the last, by their stamps),
    # so a busy machine that delays our reading does not change the rates.
    counts = {}
    first = last = None
    start = time.time()
    while time.time() - start < 4.0:
        msg = m.recv_match(blocking=True, timeout=0.5)
        if msg is None:
            continue
        # pymavlink 2.4.50's dialects lack ESC_STATUS (291): it arrives undecoded.
        name = "ESC_STATUS" if msg.get_type() == "UNKNOWN_291" else msg.get_type()
        if name == "ODOMETRY":
            if first is None:
                first = msg.time_usec
                continue
            last = msg.time_usec
        if first is not None:
            counts[name] = counts.get(name, 0) + 1
    span = (last - first) * 1e-6
    assert span > 3.0, f"{span} s of the vehicle's time in 4 s"
    expect = {"ATTITUDE": 100, "ODOMETRY": 100, "LOCAL_POSITION_NED": 50, "HIGHRES_IMU": 50, "ATTITUDE_QUATERNION": 50,
              "SYS_STATUS": 5, "EXTENDED_SYS_STATE": 5, "ESC_STATUS": 10, "GLOBAL_POSITION_INT": 10, "ATTITUDE_TARGET": 10, "HEARTBEAT": 1}
    for name, hz in expect.items():
        got = counts.get(name, 0) / span
        assert abs(got - hz) <= max(0.1 * hz, 1.0), f"{name}: {got} Hz, expected {hz}"
    # And SET_MESSAGE_INTERVAL changes one.
    m.mav.command_long_send(1, 1, mavutil.mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, 0, 32, 200000, 0, 0, 0, 0, 0)
    recv(m, "COMMAND_ACK", cond=lambda a: a.command == mavutil.mavlink.MAV_CMD_SET_MESSAGE_INTERVAL and a.result == 0)
    time.sleep(0.3)
    while m.recv_match(blocking=False) is not None:
        pass  # what was sent at the old rate
    # Stamped within 3 s of the vehicle's time.
    stamps = []
    start = time.time()
    while time.time() - start < 10.0 and (not stamps or stamps[-1] < stamps[0] + 3000):
        p = m.recv_match(type="LOCAL_POSITION_NED", blocking=True, timeout=0.5)
        if p is not None:
            stamps.append(p.time_boot_ms)
    n = sum(1 for t in stamps if t < stamps[0] + 3000)
    assert 13 <= n <= 17, f"5 Hz: {n} in 3 s"
