"""`vehicle-sim --flight-stack px4` as PX4's simulator, driven by a client written from PX4's
`simulator_mavlink` (src/modules/simulation/simulator_mavlink/SimulatorMavlink.cpp), in
pymavlink, not from our Rust code: PX4 is the TCP client of port 4560 + i; it sends a HEARTBEAT
and asks for HIL_STATE_QUATERNION every 5 ms; it reads HIL_SENSOR (its clock is time_usec),
HIL_GPS and HIL_STATE_QUATERNION, and answers each HIL_SENSOR with HIL_ACTUATOR_CONTROLS
(flags bit 0: lockstep, mode bit 128: armed)."""

import math
import subprocess
import time

import pytest
from pymavlink import mavutil

from conftest import binary, free_udp_port, stop_process

G = 9.80665  # the Table 1 airframe's g is 9.81; either is within the noise bound below
HOME = (47.397742, 8.545594, 488.0)
M = mavutil.mavlink


@pytest.fixture
def simulator(tmp_path):
    port = free_udp_port()
    log = open(tmp_path / "vehicle-sim.log", "w")
    proc = subprocess.Popen(
        [str(binary("vehicle-sim")), "--flight-stack", "px4", "--sim-port-base", str(port),
         "--data-dir", "none"],
        stdout=subprocess.DEVNULL, stderr=log,
    )
    deadline = time.time() + 10
    conn = None
    while time.time() < deadline:
        try:
            conn = mavutil.mavlink_connection(f"tcp:127.0.0.1:{port}", source_system=1,
                                              source_component=1, autoreconnect=False)
            break
        except OSError:
            time.sleep(0.05)
    assert conn is not None, "vehicle-sim did not listen on TCP"

    def read_log():
        log.flush()
        return (tmp_path / "vehicle-sim.log").read_text()

    yield conn, proc, read_log
    conn.close()
    assert stop_process(proc) == 0, read_log()
    log.close()


def hello(conn):
    """What PX4 sends first: a HEARTBEAT (autopilot 12) and SET_MESSAGE_INTERVAL(115, 5000)."""
    conn.mav.heartbeat_send(M.MAV_TYPE_GENERIC, 12, 0, 0, 0)
    conn.mav.command_long_send(0, 0, M.MAV_CMD_SET_MESSAGE_INTERVAL, 0, 115, 5000, 0, 0, 0, 0, 0)


def collect(conn, n_sensors, timeout=10.0):
    """Messages until `n_sensors` HIL_SENSORs have come."""
    out, sensors = [], 0
    deadline = time.time() + timeout
    while sensors < n_sensors:
        assert time.time() < deadline, f"{sensors} of {n_sensors} HIL_SENSOR in {timeout} s"
        m = conn.recv_match(blocking=True, timeout=max(0.01, deadline - time.time()))
        if m is None:
            continue
        out.append(m)
        sensors += m.get_type() == "HIL_SENSOR"
    return out


def actuators(conn, t_us, u, lockstep=True, armed=True):
    controls = [u] * 4 + [0.0] * 12
    conn.mav.hil_actuator_controls_send(t_us, controls, (128 if armed else 0) | 1,
                                        1 if lockstep else 0)


def establish(conn):
    """PX4's start: the hello, sensors at the simulator's pace until the first answer, then the
    newest sensor's time (what the next answer must carry), once the stream has stopped."""
    hello(conn)
    t = [m for m in collect(conn, 2) if m.get_type() == "HIL_SENSOR"][-1].time_usec
    actuators(conn, t, 0.0)
    while True:
        m = quiet_for(conn, 0.2)
        if m is None:
            return t
        t = m.time_usec


def quiet_for(conn, seconds, kind="HIL_SENSOR"):
    """No message of `kind` for `seconds` of wall time."""
    deadline = time.time() + seconds
    while time.time() < deadline:
        m = conn.recv_match(type=kind, blocking=True, timeout=max(0.01, deadline - time.time()))
        if m is not None:
            return m
    return None


def test_a_sensor_stream_at_px4s_rates_before_the_first_actuator_message(simulator):
    conn, _, _ = simulator
    hello(conn)
    msgs = collect(conn, 250)  # 1 s of simulated time at 250 Hz
    sensors = [m for m in msgs if m.get_type() == "HIL_SENSOR"]
    times = [m.time_usec for m in sensors]
    assert times == [4000 * (k + 1) for k in range(250)], times[:5]
    mag = sum(1 for m in sensors if m.fields_updated & 0b111000000)
    baro = sum(1 for m in sensors if m.fields_updated & 0b1101000000000 == 0b1101000000000)
    assert all(m.fields_updated & 0b111111 == 0b111111 for m in sensors)
    assert 99 <= mag <= 101 and 49 <= baro <= 51, (mag, baro)
    gps = [m for m in msgs if m.get_type() == "HIL_GPS"]
    assert 5 <= len(gps) <= 6
    truth = [m for m in msgs if m.get_type() == "HIL_STATE_QUATERNION"]
    assert 150 <= len(truth) <= 201, len(truth)


def test_at_rest_the_accelerometer_reads_minus_g_on_z_frd_and_gps_and_truth_agree(simulator):
    conn, _, _ = simulator
    hello(conn)
    msgs = collect(conn, 100)
    sensors = [m for m in msgs if m.get_type() == "HIL_SENSOR"]
    zs = [m.zacc for m in sensors]
    mean_z = sum(zs) / len(zs)
    assert abs(mean_z + G) < 0.05, mean_z
    assert all(abs(z + G) < 0.7 for z in zs), min(zs)
    assert all(abs(m.xacc) < 0.7 and abs(m.yacc) < 0.7 for m in sensors)
    # The barometer: the standard atmosphere at 488 m, about 955 hPa.
    p = [m.abs_pressure for m in sensors if m.fields_updated & (1 << 9)]
    assert all(abs(x - 1013.25 * (1 - 2.25577e-5 * HOME[2]) ** 5.25588) < 0.1 for x in p)
    gps = next(m for m in msgs if m.get_type() == "HIL_GPS")
    assert gps.fix_type == 3 and gps.satellites_visible >= 6
    assert abs(gps.lat * 1e-7 - HOME[0]) < 1e-6 and abs(gps.lon * 1e-7 - HOME[1]) < 1e-6
    assert abs(gps.alt * 1e-3 - HOME[2]) < 0.01
    assert (gps.vn, gps.ve, gps.vd) == (0, 0, 0)
    truth = next(m for m in msgs if m.get_type() == "HIL_STATE_QUATERNION")
    assert (truth.lat, truth.lon, truth.alt) == (gps.lat, gps.lon, gps.alt)
    q = truth.attitude_quaternion
    assert abs(math.sqrt(sum(x * x for x in q)) - 1) < 1e-6


def test_lockstep_no_physics_advance_without_an_actuator_message(simulator):
    conn, _, read_log = simulator
    t = establish(conn)
    z0 = None
    for k in range(50):
        actuators(conn, t, 1.0)
        m = conn.recv_match(type="HIL_SENSOR", blocking=True, timeout=5)
        assert m is not None, f"no HIL_SENSOR after answer {k}: {read_log()}"
        assert m.time_usec == t + 4000
        t = m.time_usec
        if z0 is None:
            z0 = m.zacc
    # Full throttle climbs: the accelerometer reads more than g (thrust over weight).
    assert m.zacc < -G - 1.0, (z0, m.zacc)
    # Without an answer, nothing: time stands still.
    assert quiet_for(conn, 0.5) is None
    # An answer to an older time does not step either.
    actuators(conn, t - 4000, 1.0)
    assert quiet_for(conn, 0.3) is None
    actuators(conn, t, 0.0)
    m = conn.recv_match(type="HIL_SENSOR", blocking=True, timeout=5)
    assert m is not None and m.time_usec == t + 4000


def test_a_nan_or_out_of_range_actuator_message_is_refused_with_a_clear_log(simulator):
    conn, proc, read_log = simulator
    t = establish(conn)
    actuators(conn, t, 0.5)
    t = conn.recv_match(type="HIL_SENSOR", blocking=True, timeout=5).time_usec
    for bad in (float("nan"), 1.5, -0.2):
        actuators(conn, t, bad)
        assert quiet_for(conn, 0.3) is None, f"{bad} moved the plant"
    assert proc.poll() is None
    log = read_log()
    assert "HIL_ACTUATOR_CONTROLS refused: controls[0] = NaN is not within [0, 1]" in log, log
    assert "nothing moved" in log
    # A good one steps again.
    actuators(conn, t, 0.5)
    m = conn.recv_match(type="HIL_SENSOR", blocking=True, timeout=5)
    assert m is not None and m.time_usec == t + 4000


def test_in_lockstep_the_simulator_keeps_real_time_by_default(simulator):
    """PX4 answers each step at once, and yet simulated time does not outrun the wall clock
    (as Gazebo's lockstep at a real-time factor of 1): PX4's link timeouts run on simulated
    time, and a ground station's heartbeats come once a wall second. A busy machine can only
    make the steps slower, so the bound holds under any load."""
    conn, _, read_log = simulator
    t = establish(conn)
    t_start, wall_start = t, time.monotonic()
    for k in range(100):
        actuators(conn, t, 0.0)
        m = conn.recv_match(type="HIL_SENSOR", blocking=True, timeout=5)
        assert m is not None, f"no HIL_SENSOR after answer {k}: {read_log()}"
        t = m.time_usec
    wall = time.monotonic() - wall_start
    simulated = (t - t_start) * 1e-6
    assert simulated == pytest.approx(0.4)
    assert wall >= simulated - 0.02, (wall, simulated)


def px4_gps(hil_gps, failure, held):
    """What PX4's SimulatorMavlink publishes as `sensor_gps` for one HIL_GPS under PX4's own GPS
    failure (`failure gps -t stuck|wrong`, handled on PX4's side of the link): stuck republishes
    the fix it held, wrong adds 1 deg to latitude and longitude and 100 m to the altitude."""
    if failure == "stuck":
        return held
    fix = (hil_gps.lat * 1e-7, hil_gps.lon * 1e-7, hil_gps.alt * 1e-3)
    if failure == "wrong":
        fix = (fix[0] + 1.0, fix[1] + 1.0, fix[2] + 100.0)
    return fix


def test_px4s_own_gps_failures_act_on_a_hil_gps_that_keeps_coming(simulator):
    """PX4 fails its GPS itself, on what the simulator sends: a stuck GPS is republished only as
    HIL_GPS arrives, a wrong one is offset from it. So the simulator must keep sending HIL_GPS at
    its GPS rate while the vehicle moves, in lockstep, whatever PX4 does with it."""
    conn, _, read_log = simulator
    t = establish(conn)
    per_phase = {}
    held = None
    for phase in ("working", "stuck", "wrong"):
        fixes, raw = [], []
        for _ in range(250):  # 1 s of simulated time at full throttle: climbing
            actuators(conn, t, 1.0)
            while True:
                m = conn.recv_match(blocking=True, timeout=5)
                assert m is not None, f"no answer in phase {phase}: {read_log()}"
                if m.get_type() == "HIL_GPS":
                    raw.append(m)
                    held = px4_gps(m, phase, held)
                    fixes.append(held)
                if m.get_type() == "HIL_SENSOR":
                    t = m.time_usec
                    break
        per_phase[phase] = (fixes, raw)
    for phase, (fixes, raw) in per_phase.items():
        # The airframe's GPS rate (5 Hz, SIH's) in simulated time: 5 fixes a second, every phase.
        assert 4 <= len(raw) <= 6, (phase, len(raw))
        ts = [m.time_usec for m in raw]
        assert all(196_000 <= b - a <= 204_000 for a, b in zip(ts, ts[1:])), (phase, ts)
    working, stuck, wrong = (per_phase[p] for p in ("working", "stuck", "wrong"))
    # The plant climbs all along, and HIL_GPS says so ...
    alts = [m.alt for m in working[1] + stuck[1] + wrong[1]]
    assert alts[-1] - alts[0] > 1000, alts
    # ... while PX4's stuck GPS holds one fix and its wrong one is a degree off.
    assert len(set(stuck[0])) == 1 and stuck[0][0] == working[0][-1]
    lat, lon, alt = wrong[0][0]
    assert abs(lat - wrong[1][0].lat * 1e-7 - 1.0) < 1e-9 and abs(alt - wrong[1][0].alt * 1e-3 - 100) < 1e-6
