"""Both binaries' `.tlog`s read back with pymavlink and `mavlogdump.py`, and hold the frames
the test sent and saw: vehicle-sim's (what a pymavlink client exchanged with it) and
`offboard fly`'s (a short lockstep flight), each checked against the other side."""

import subprocess
import sys
import time
from pathlib import Path

from pymavlink import mavutil

from conftest import Vehicle, binary


def frames(path):
    """(type, system, component, seq, fields) of every frame in a .tlog, via pymavlink."""
    log = mavutil.mavlink_connection(str(path))
    out = []
    while True:
        m = log.recv_match()
        if m is None:
            return out
        if m.get_type() == "BAD_DATA":
            continue
        out.append((m.get_type(), m.get_srcSystem(), m.get_srcComponent(), m.get_seq(), m.to_dict()))


def mavlogdump(path):
    tool = str(Path(sys.executable).with_name("mavlogdump.py"))
    r = subprocess.run([sys.executable, tool, str(path)], capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr[-2000:]
    return r.stdout


def test_vehicle_sim_tlog_holds_what_a_client_sent_and_saw(tmp_path):
    tlog = tmp_path / "vehicle.tlog"
    v = Vehicle(tmp_path, extra=("--tlog", str(tlog)))
    try:
        m = mavutil.mavlink_connection(f"udpin:127.0.0.1:{v.client_port}", source_system=245, source_component=190)
        assert m.wait_heartbeat(timeout=10)
        m.mav.command_long_send(1, 1, mavutil.mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0)
        m.mav.param_request_read_send(1, 1, b"SIM_MASS", -1)
        seen = []
        t0 = time.time()
        while time.time() - t0 < 2.0:
            r = m.recv_match(blocking=True, timeout=0.5)
            if r is not None and r.get_srcSystem() == 1:
                seen.append((r.get_type(), r.get_seq()))
    finally:
        assert v.stop() == 0, v.log()[-2000:]  # Ctrl-C: the log is flushed on the way out
    logged = frames(tlog)
    sent_by_vehicle = {(t, seq) for t, sysid, _, seq, _ in logged if sysid == 1}
    missing = [f for f in seen if f not in sent_by_vehicle]
    assert seen and not missing, f"{len(missing)} of {len(seen)} frames the client saw are not in the log: {missing[:5]}"
    assert ("COMMAND_ACK" in {t for t, _ in seen}) and ("PARAM_VALUE" in {t for t, _ in seen})
    arm = [f for t, sysid, _, _, f in logged if t == "COMMAND_LONG" and sysid == 245]
    assert len(arm) == 1 and arm[0]["command"] == 400 and arm[0]["param1"] == 1.0, arm
    assert "PARAM_REQUEST_READ" in mavlogdump(tlog), "mavlogdump reads the received frames too"


def test_offboard_tlog_matches_the_vehicles(tmp_path):
    vtlog, otlog = tmp_path / "vehicle.tlog", tmp_path / "offboard.tlog"
    v = Vehicle(tmp_path, extra=("--lockstep", "--tlog", str(vtlog)))
    try:
        r = subprocess.run(
            [str(binary("offboard")), "fly", "--connect", f"udpout:127.0.0.1:{v.port}", "--lockstep",
             "--duration", "2", "--tlog", str(otlog)],
            capture_output=True, text=True, timeout=120,
        )
        assert r.returncode == 0, r.stderr[-2000:]
    finally:
        assert v.stop() == 0, v.log()[-2000:]
    off, veh = frames(otlog), frames(vtlog)
    kinds = {}
    for t, sysid, *_ in off:
        kinds[(t, sysid)] = kinds.get((t, sysid), 0) + 1
    # Sent: rotor-speed setpoints every 10 ms over the climb, 2 s and the landing; commands.
    assert kinds.get(("HIL_ACTUATOR_CONTROLS", 255), 0) > 800, kinds
    assert kinds.get(("ODOMETRY", 1), 0) > 800, kinds
    sent_commands = [(seq, f["command"]) for t, sysid, _, seq, f in off if t == "COMMAND_LONG" and sysid == 255]
    assert {400, 176, 21} <= {c for _, c in sent_commands}, sent_commands
    # Every command the offboard logged as sent is in the vehicle's log as received, same seq.
    received = {(seq, f["command"]) for t, sysid, _, seq, f in veh if t == "COMMAND_LONG" and sysid == 255}
    assert set(sent_commands) <= received, (sent_commands, received)
    # And every ACK the offboard logged as received, the vehicle logged as sent.
    acks_in = {(seq, f["command"]) for t, sysid, _, seq, f in off if t == "COMMAND_ACK" and sysid == 1}
    acks_out = {(seq, f["command"]) for t, sysid, _, seq, f in veh if t == "COMMAND_ACK" and sysid == 1}
    assert acks_in and acks_in <= acks_out
    assert "HIL_ACTUATOR_CONTROLS" in mavlogdump(otlog)
