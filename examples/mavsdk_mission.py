#!/usr/bin/env python3
"""Upload a 4-waypoint mission with MAVSDK, fly it, then return to launch.

    cargo run --release -p vehicle-sim          # streams to 127.0.0.1:14540, as PX4 SITL does
    python examples/mavsdk_mission.py --listen udpin://0.0.0.0:14540

The same script flies a PX4 SITL vehicle: waypoints are latitude and longitude around home.
"""

import argparse
import asyncio
import math
import sys

from mavsdk.asyncio import ComponentType, Configuration, Mavsdk
from mavsdk.asyncio.plugins.action import ActionAsync
from mavsdk.asyncio.plugins.mission import MissionAsync
from mavsdk.asyncio.plugins.telemetry import TelemetryAsync
from mavsdk.plugins.mission import MissionItem, MissionPlan

EARTH_RADIUS = 6378137.0


def waypoint(home, north, east, altitude, speed):
    """A fly-through waypoint `north`, `east` m from `home` (lat, lon), `altitude` m above it."""
    lat = home[0] + math.degrees(north / EARTH_RADIUS)
    lon = home[1] + math.degrees(east / (EARTH_RADIUS * math.cos(math.radians(home[0]))))
    nan = float("nan")
    return MissionItem(
        latitude_deg=lat, longitude_deg=lon, relative_altitude_m=altitude, speed_m_s=speed,
        is_fly_through=True, gimbal_pitch_deg=nan, gimbal_yaw_deg=nan,
        camera_action=MissionItem.CameraAction.NONE, loiter_time_s=nan, camera_photo_interval_s=nan,
        acceptance_radius_m=0.5, yaw_deg=nan, camera_photo_distance_m=nan,
        vehicle_action=MissionItem.VehicleAction.NONE,
    )


async def main(listen, side, altitude):
    async with Mavsdk(Configuration.create_with_component_type(ComponentType.GROUND_STATION)) as mavsdk:
        await mavsdk.add_any_connection(listen)
        system = await mavsdk.first_autopilot(timeout_s=10.0)
        if system is None:
            sys.exit("no autopilot")
        tel, action, mission = TelemetryAsync(system), ActionAsync(system), MissionAsync(system)
        while not (await tel.health()).is_home_position_ok:
            await asyncio.sleep(0.2)
        home = await tel.home()
        origin = (home.latitude_deg, home.longitude_deg)
        corners = [(side, 0), (side, side), (0, side), (0, 0)]
        plan = MissionPlan([waypoint(origin, n, e, altitude, 3.0) for n, e in corners])
        await mission.upload_mission(plan)
        print(f"uploaded {len(corners)} waypoints")
        await action.set_return_to_launch_altitude(altitude + 2.0)
        await action.arm()
        await mission.start_mission()
        last = -1
        while not await mission.is_mission_finished():
            p = await mission.mission_progress()
            if p.current != last:
                print(f"mission item {p.current} of {p.total}")
                last = p.current
            await asyncio.sleep(0.2)
        print("mission finished: returning to launch")
        await action.return_to_launch()
        while await tel.armed():
            await asyncio.sleep(0.2)
        print("landed and disarmed")


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--listen", default="udpin://0.0.0.0:14540")
    ap.add_argument("--side", type=float, default=5.0, help="side of the square, m")
    ap.add_argument("--altitude", type=float, default=3.0, help="above home, m")
    a = ap.parse_args()
    asyncio.run(asyncio.wait_for(main(a.listen, a.side, a.altitude), 150))
