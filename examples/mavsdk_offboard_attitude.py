#!/usr/bin/env python3
"""Climb and lean with MAVSDK offboard attitude setpoints, hand back to HOLD, then land.

    cargo run --release -p vehicle-sim
    python examples/mavsdk_offboard_attitude.py --listen udpin://0.0.0.0:14540
"""

import argparse
import asyncio
import sys

from mavsdk.asyncio import ComponentType, Configuration, Mavsdk
from mavsdk.asyncio.plugins.action import ActionAsync
from mavsdk.asyncio.plugins.offboard import OffboardAsync
from mavsdk.asyncio.plugins.telemetry import TelemetryAsync
from mavsdk.plugins.offboard import Attitude

HOVER = 0.468 * 9.81 / 11.92  # normalised thrust that carries vehicle-sim's Table 1 airframe


async def main(listen):
    async with Mavsdk(Configuration.create_with_component_type(ComponentType.GROUND_STATION)) as mavsdk:
        await mavsdk.add_any_connection(listen)
        system = await mavsdk.first_autopilot(timeout_s=10.0)
        if system is None:
            sys.exit("no autopilot")
        tel, action, offboard = TelemetryAsync(system), ActionAsync(system), OffboardAsync(system)
        await action.arm()
        await offboard.set_attitude(Attitude(0.0, 0.0, 0.0, HOVER * 1.25))  # roll, pitch, yaw (deg), thrust
        await offboard.start()
        await asyncio.sleep(2.0)
        p0 = (await tel.position_velocity_ned()).position
        print(f"climbed to {-p0.down_m:.2f} m")
        # Lean 5 deg right at about hover thrust: drift east.
        await offboard.set_attitude(Attitude(5.0, 0.0, 0.0, HOVER / 0.996))
        await asyncio.sleep(2.0)
        p1 = (await tel.position_velocity_ned()).position
        print(f"moved east {p1.east_m - p0.east_m:.2f} m")
        if not p1.east_m > p0.east_m + 0.2:
            sys.exit("rolling right did not move east")
        await offboard.stop()  # HOLD
        await action.land()
        while await tel.armed():
            await asyncio.sleep(0.2)
        print("landed and disarmed")


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--listen", default="udpin://0.0.0.0:14540")
    asyncio.run(asyncio.wait_for(main(ap.parse_args().listen), 120))
