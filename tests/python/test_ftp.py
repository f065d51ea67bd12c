"""MAVLink FTP through MAVSDK's ftp plugin, both forms, against the real vehicle-sim
binary: the vehicle's data folder listed, read (plain and burst), written, checked by CRC32 and
cleaned up; every way out of the folder (`..`, absolute paths, symbolic links) refused."""

import asyncio
import os
from pathlib import Path

import pytest

from mavsdk_adapters import Grpc, Native

FORMS = [Native, Grpc]


def run(coro, timeout=90):
    return asyncio.run(asyncio.wait_for(coro, timeout))


def connected(form, vehicle, body):
    async def go():
        d = form()
        try:
            await d.connect(vehicle.client_port)
            await body(d)
        finally:
            await d.close()

    run(go())


def data_dir(vehicle):
    """The vehicle's own folder: `--data-dir` holds one a vehicle, named by its instance."""
    base = Path(vehicle.proc.args[vehicle.proc.args.index("--data-dir") + 1])
    return base / str(vehicle.instance)


@pytest.mark.parametrize("form", FORMS, ids=lambda f: f.name)
def test_list_read_write_crc_and_remove_in_the_vehicles_folder(vehicle, form, tmp_path):
    data = data_dir(vehicle)
    (data / "logs").mkdir(parents=True, exist_ok=True)
    blob = bytes((i * 7) % 251 for i in range(100_000))  # three 35 kB bursts
    (data / "logs" / "flight.bin").write_bytes(blob)

    async def body(d):
        listing = await d.ftp_list("/")
        assert ("logs", "DIRECTORY", 0) in listing, listing
        assert await d.ftp_list("/logs") == [("flight.bin", "FILE", len(blob))]

        for burst in (False, True):
            out = tmp_path / f"down-{burst}"
            out.mkdir()
            await d.ftp_download("/logs/flight.bin", str(out), burst)
            assert (out / "flight.bin").read_bytes() == blob, f"burst {burst}"

        up = tmp_path / "plan.txt"
        up.write_text("QGC WPL 110\n")
        await d.ftp_create_directory("/missions")
        await d.ftp_upload(str(up), "/missions")
        assert (data / "missions" / "plan.txt").read_text() == "QGC WPL 110\n"
        assert await d.ftp_identical(str(up), "/missions/plan.txt")
        up.write_text("QGC WPL 110\nchanged\n")
        assert not await d.ftp_identical(str(up), "/missions/plan.txt")
        await d.ftp_remove_file("/missions/plan.txt")
        assert not (data / "missions" / "plan.txt").exists()

    connected(form, vehicle, body)


@pytest.mark.parametrize("form", FORMS, ids=lambda f: f.name)
def test_no_path_leaves_the_folder(vehicle, form, tmp_path):
    data = data_dir(vehicle)
    data.mkdir(parents=True, exist_ok=True)
    secret = data.parent.parent / "secret.txt"
    secret.write_text("outside the sandbox")
    os.symlink(secret, data / "link.txt")
    os.symlink(secret.parent, data / "up")

    async def body(d):
        for path in ["../secret.txt", "/../secret.txt", "/link.txt", "/up/secret.txt", str(secret)]:
            out = tmp_path / "x"
            out.mkdir(exist_ok=True)
            with pytest.raises(Exception):
                await d.ftp_download(path, str(out), False)
            # MAVSDK opens the local file before asking: it may be there, but empty.
            for got in out.iterdir():
                assert b"outside" not in got.read_bytes(), (path, got)
        with pytest.raises(Exception):
            await d.ftp_remove_file("/up/secret.txt")
        with pytest.raises(Exception):
            await d.ftp_list("/up")
        assert secret.read_text() == "outside the sandbox"
        names = [n for n, _, _ in await d.ftp_list("/")]
        assert "link.txt" not in names and "up" not in names, names

    connected(form, vehicle, body)
