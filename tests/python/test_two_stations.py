"""Two ground stations at once, each on its own port, as PX4 keeps a transfer for each MAVLink
link: MAVSDK's native form and its gRPC form download the same flight log at the same time and
each gets the file byte for byte; one uploads a mission while the other uploads a geofence, and
both lists are accepted and served."""

import asyncio
from pathlib import Path

from conftest import free_udp_port
from mavsdk_adapters import Grpc, Native, wait_until
from test_logs import fly_up_and_down, logs_on_disk
from test_missions import SQUARE, geodetic


def data_folder(vehicle):
    base = Path(vehicle.proc.args[vehicle.proc.args.index("--data-dir") + 1])
    return base / str(vehicle.instance)


def run(coro, timeout=120):
    return asyncio.run(asyncio.wait_for(coro, timeout))


def two_stations(make_vehicle):
    """A vehicle streaming to two ground stations' ports, and the second port."""
    second = free_udp_port()
    v = make_vehicle(extra=["--remote", f"127.0.0.1:{second}"])
    return v, second


async def connected(v, second):
    """MAVSDK's native form on the vehicle's first port, its gRPC form on the second."""
    a, b = Native(), Grpc()
    await a.connect(v.client_port)
    await b.connect(second)
    return a, b


def test_two_stations_download_the_same_log_at_once(make_vehicle, tmp_path):
    v, second = two_stations(make_vehicle)

    async def body():
        a, b = await connected(v, second)
        try:
            await fly_up_and_down(a)
            await asyncio.sleep(0.5)  # the log closes at the vehicle's next housekeeping
            on_disk = logs_on_disk(v)
            assert len(on_disk) == 1, on_disk
            want = on_disk[0].read_bytes()
            ea = (await a.log_entries())[0]
            eb = (await b.log_entries())[0]
            assert ea.size_bytes == eb.size_bytes == len(want)
            pa, pb = tmp_path / "a.ulg", tmp_path / "b.ulg"
            await asyncio.gather(a.log_download(ea, str(pa)), b.log_download(eb, str(pb)))
            assert pa.read_bytes() == want, "the first station's download is the file"
            assert pb.read_bytes() == want, "the second station's download is the file"
        finally:
            await a.close()
            await b.close()

    run(body())


def test_a_mission_and_a_geofence_uploaded_at_once_by_two_stations(make_vehicle):
    v, second = two_stations(make_vehicle)

    async def body():
        a, b = await connected(v, second)
        try:
            home = await b.home()
            points = [(*geodetic(n, e), 3.0) for n, e in SQUARE]
            corners = [
                (home[0] + dn * 1e-4, home[1] + de * 1e-4)
                for dn, de in [(-1, -1), (-1, 1), (1, 1), (1, -1)]
            ]
            await asyncio.gather(a.upload_mission(points, speed=3.0), b.upload_geofence(corners))
            back = await a.download_mission()
            assert len(back) == len(points), back
            for (lat, lon, alt), (blat, blon, balt) in zip(points, back):
                assert abs(lat - blat) < 1e-6 and abs(lon - blon) < 1e-6 and abs(alt - balt) < 1e-3
        finally:
            await a.close()
            await b.close()

    run(body())
    # Both lists are kept in the data folder (each written before its MISSION_ACK went out).
    # QGC WPL 110: a header, then one item a line, its command the fourth field.
    for name, command, items in [("mission.waypoints", 16, 4), ("fence.waypoints", 5001, 4)]:
        lines = (data_folder(v) / name).read_text().splitlines()
        assert lines[0].startswith("QGC WPL 110"), (name, lines)
        commands = [int(line.split("\t")[3]) for line in lines[1:]]
        assert commands.count(command) == items, (name, commands)
