#!/usr/bin/env python3
"""Fly a 3 m square at 2 m with MAVSDK offboard position setpoints, then land.

    cargo run --release -p vehicle-sim          # streams to 127.0.0.1:14540, as PX4 SITL does
    python examples/mavsdk_offboard_square.py --listen udpin://0.0.0.0:14540
"""

import argparse
import asyncio
import math
import sys

from mavsdk.asyncio import ComponentType, Configuration, Mavsdk
from mavsdk.asyncio.plugins.action import ActionAsync
from mavsdk.asyncio.plugins.offboard import OffboardAsync
from mavsdk.asyncio.plugins.telemetry import TelemetryAsync
from mavsdk.plugins.offboard import PositionNedYaw


async def reach(tel, target, tol=0.3, timeout=20.0):
    loop = asyncio.get_running_loop()
    deadline = loop.time() + timeout
    while loop.time() < deadline:
        p = (await tel.position_velocity_ned()).position
        if math.dist((p.north_m, p.east_m, p.down_m), target) < tol:
            return
        await asyncio.sleep(0.1)
    raise RuntimeError(f"did not reach {target}")


async def main(listen):
    async with Mavsdk(Configuration.create_with_component_type(ComponentType.GROUND_STATION)) as mavsdk:
        await mavsdk.add_any_connection(listen)
        system = await mavsdk.first_autopilot(timeout_s=10.0)
        if system is None:
            sys.exit("no autopilot")
        tel, action, offboard = TelemetryAsync(system), ActionAsync(system), OffboardAsync(system)
        await action.arm()
        corners = [(0, 0, -2), (3, 0, -2), (3, 3, -2), (0, 3, -2), (0, 0, -2)]
        await offboard.set_position_ned(PositionNedYaw(*corners[0], 0.0))
        await offboard.start()
        for c in corners:
            await offboard.set_position_ned(PositionNedYaw(*c, 0.0))
            await reach(tel, c)
            print(f"reached {c}")
        await offboard.stop()
        await action.land()
        while await tel.armed():
            await asyncio.sleep(0.2)
        print("landed and disarmed")


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--listen", default="udpin://0.0.0.0:14540")
    asyncio.run(asyncio.wait_for(main(ap.parse_args().listen), 120))
