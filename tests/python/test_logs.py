"""Flight logs through MAVSDK's log_files plugin, both forms, against the real
vehicle-sim binary. As PX4 SITL (SDLOG_MODE 1), a log is written from start until the first
disarming, then one for each arm-to-disarm: a flight (arm, take off, land, disarm) closes the
first, which is listed with its size, downloaded byte for byte, read back by pyulog with the
topics PX4's tools plot, and erased."""

import asyncio
from pathlib import Path

import pytest
from pyulog import ULog

from mavsdk_adapters import Grpc, Native, wait_until

FORMS = [Native, Grpc]


def run(coro, timeout=120):
    return asyncio.run(asyncio.wait_for(coro, timeout))


def logs_on_disk(vehicle):
    base = Path(vehicle.proc.args[vehicle.proc.args.index("--data-dir") + 1])
    return sorted((base / str(vehicle.instance) / "log").glob("*/*.ulg"))


async def fly_up_and_down(d):
    await d.arm()
    await d.takeoff()
    await wait_until(lambda: _above(d, 2.0), 20, "climbed past 2 m")
    await d.land()

    async def disarmed():
        return not await d.armed()

    await wait_until(disarmed, 30, "landed and disarmed")


async def _above(d, metres):
    n, e, down = await d.position_ned()
    return -down > metres


@pytest.mark.parametrize("form", FORMS, ids=lambda f: f.name)
def test_a_flight_leaves_one_ulog_listed_downloaded_and_erased(vehicle, form, tmp_path):
    async def body():
        d = form()
        try:
            await d.connect(vehicle.client_port)
            assert len(await d.log_entries()) == 1, "the log from start, being written"
            await fly_up_and_down(d)
            await asyncio.sleep(0.5)  # the log closes at the vehicle's next housekeeping (50 ms)

            on_disk = logs_on_disk(vehicle)
            assert len(on_disk) == 1, on_disk
            entries = await d.log_entries()
            assert len(entries) == 1
            assert entries[0].id == 0
            assert entries[0].size_bytes == on_disk[0].stat().st_size
            assert entries[0].date.startswith(on_disk[0].parent.name), (entries[0].date, on_disk[0])

            out = tmp_path / "flight.ulg"
            await d.log_download(entries[0], str(out))
            assert out.read_bytes() == on_disk[0].read_bytes()

            await d.log_erase()
            await wait_until(lambda: _no_logs(d), 5, "logs erased")
            assert logs_on_disk(vehicle) == []

            # The next flight is a log of its own, from arming to disarming.
            await fly_up_and_down(d)
            await asyncio.sleep(0.5)
            assert len(await d.log_entries()) == 1
        finally:
            await d.close()
        return out

    out = run(body())
    u = ULog(str(out))
    topics = {t.name: t for t in u.data_list}
    for name in ["vehicle_local_position", "vehicle_attitude", "vehicle_attitude_setpoint",
                 "vehicle_local_position_setpoint", "actuator_outputs", "battery_status",
                 "vehicle_status"]:
        assert name in topics, f"{name} not logged: {sorted(topics)}"
        t = topics[name].data["timestamp"]
        assert all(a < b for a, b in zip(t, t[1:])), f"{name}: timestamps go forward"
        assert u.start_timestamp <= t[0] and t[-1] <= u.last_timestamp
    lp = topics["vehicle_local_position"].data
    assert min(lp["z"]) < -2.0, "the climb is in the log (NED: up is negative z)"
    status = topics["vehicle_status"].data
    arming = [int(a) for a in status["arming_state"]]
    changes = [a for i, a in enumerate(arming) if i == 0 or arming[i - 1] != a]
    assert changes == [1, 2, 1], "standby, armed, disarmed"
    assert 18 in set(status["nav_state"]), "AUTO_LAND (nav_state 18) logged"
    assert u.initial_parameters["MPC_XY_CRUISE"] > 0, "the parameters are in the log"
    assert any("Armed" in m.message for m in u.logged_messages)


async def _no_logs(d):
    return await d.log_entries() == []


@pytest.mark.parametrize("form", FORMS, ids=lambda f: f.name)
def test_log_streaming_sends_a_ulog_pyulog_reads(vehicle, form, tmp_path):
    """MAVSDK's log_streaming (MAV_CMD_LOGGING_START, LOGGING_DATA_ACKED for the definitions,
    LOGGING_DATA for the samples, LOGGING_STOP): what arrives in 4 s of a hover is a ULog that
    starts with its header and definitions and holds the flight's samples."""
    async def body():
        d = form()
        try:
            await d.connect(vehicle.client_port)
            await d.arm()
            await d.takeoff()
            await wait_until(lambda: _above(d, 2.0), 20, "climbed past 2 m")
            return await d.log_stream(4.0)
        finally:
            await d.close()

    data = run(body())
    assert data[:7] == b"ULog\x01\x12\x35", data[:16]
    out = tmp_path / "streamed.ulg"
    out.write_bytes(data)
    u = ULog(str(out))
    lp = next(t for t in u.data_list if t.name == "vehicle_local_position").data
    assert len(lp["timestamp"]) >= 30, "4 s at 10 Hz, less what the start and stop take"
    assert min(lp["z"]) < -2.0, "streamed while hovering above 2 m"
    assert u.initial_parameters["MPC_XY_CRUISE"] > 0
