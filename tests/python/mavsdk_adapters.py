"""The two MAVSDK-Python forms users have, behind one small interface so the same test flies
both: `mavsdk` 4.x (native in-process binding) and `mavsdk-grpc` (classic `System().connect()`
with its bundled `mavsdk_server`)."""

import asyncio
import math
import time

from conftest import free_udp_port


async def wait_until(probe, timeout, what):
    """Polls `probe()` (async, returns a truthy value when done) until `timeout` s."""
    deadline = time.time() + timeout
    last = None
    while time.time() < deadline:
        last = await probe()
        if last:
            return last
        await asyncio.sleep(0.1)
    raise AssertionError(f"{what} within {timeout} s (last: {last})")


class Native:
    """`mavsdk` 4.x: Mavsdk(Configuration(...)), add_any_connection, first_autopilot."""

    name = "mavsdk"

    async def connect(self, client_port):
        from mavsdk.asyncio import ComponentType, Configuration, Mavsdk
        from mavsdk.asyncio.plugins.action import ActionAsync
        from mavsdk.asyncio.plugins.offboard import OffboardAsync
        from mavsdk.asyncio.plugins.telemetry import TelemetryAsync

        self.m = Mavsdk(Configuration.create_with_component_type(ComponentType.GROUND_STATION))
        await self.m.add_any_connection(f"udpin://127.0.0.1:{client_port}")
        self.system = await self.m.first_autopilot(timeout_s=10.0)
        assert self.system is not None, "no autopilot discovered within 10 s"
        self.tel = TelemetryAsync(self.system)
        self.act = ActionAsync(self.system)
        self.off = OffboardAsync(self.system)

    async def system_id(self):
        return await self.system.get_system_id()

    async def armed(self):
        return await self.tel.armed()

    async def flight_mode(self):
        from mavsdk.plugins.telemetry import FlightMode

        return FlightMode(int(await self.tel.flight_mode())).name

    async def landed_state(self):
        from mavsdk.plugins.telemetry import LandedState

        return LandedState(int(await self.tel.landed_state())).name

    async def position_ned(self):
        p = (await self.tel.position_velocity_ned()).position
        return (p.north_m, p.east_m, p.down_m)

    async def attitude_euler(self):
        e = await self.tel.attitude_euler()
        return (e.roll_deg, e.pitch_deg, e.yaw_deg)

    async def health(self):
        h = await self.tel.health()
        return {k: getattr(h, k) for k in ("is_gyrometer_calibration_ok", "is_accelerometer_calibration_ok", "is_magnetometer_calibration_ok", "is_local_position_ok", "is_global_position_ok", "is_home_position_ok", "is_armable")}

    async def arm(self):
        await self.act.arm()

    async def takeoff(self):
        await self.act.takeoff()

    async def land(self):
        await self.act.land()

    async def set_attitude(self, roll_deg, pitch_deg, yaw_deg, thrust):
        from mavsdk.plugins.offboard import Attitude

        await self.off.set_attitude(Attitude(roll_deg, pitch_deg, yaw_deg, thrust))

    async def set_position_ned(self, n, e, d, yaw_deg):
        from mavsdk.plugins.offboard import PositionNedYaw

        await self.off.set_position_ned(PositionNedYaw(n, e, d, yaw_deg))

    async def offboard_start(self):
        await self.off.start()

    async def offboard_stop(self):
        await self.off.stop()

    async def close(self):
        self.m.destroy()

    # Missions, return to launch, GPS, battery.
    def _items(self, points, speed):
        from mavsdk.plugins.mission import MissionItem

        return [
            MissionItem(
                latitude_deg=lat, longitude_deg=lon, relative_altitude_m=alt, speed_m_s=speed,
                is_fly_through=True, gimbal_pitch_deg=float("nan"), gimbal_yaw_deg=float("nan"),
                camera_action=MissionItem.CameraAction.NONE, loiter_time_s=float("nan"),
                camera_photo_interval_s=float("nan"), acceptance_radius_m=0.5, yaw_deg=float("nan"),
                camera_photo_distance_m=float("nan"), vehicle_action=MissionItem.VehicleAction.NONE,
            )
            for lat, lon, alt in points
        ]

    async def upload_mission(self, points, speed):
        from mavsdk.asyncio.plugins.mission import MissionAsync
        from mavsdk.plugins.mission import MissionPlan

        self.mission = MissionAsync(self.system)
        await self.mission.upload_mission(MissionPlan(self._items(points, speed)))

    async def download_mission(self):
        plan = await self.mission.download_mission()
        return [(i.latitude_deg, i.longitude_deg, i.relative_altitude_m) for i in plan.mission_items]

    async def start_mission(self):
        await self.mission.start_mission()

    async def mission_finished(self):
        return await self.mission.is_mission_finished()

    async def mission_progress(self):
        p = await self.mission.mission_progress()
        return (p.current, p.total)

    async def set_rtl_altitude(self, metres):
        await self.act.set_return_to_launch_altitude(metres)

    async def return_to_launch(self):
        await self.act.return_to_launch()

    async def gps_info(self):
        g = await self.tel.gps_info()
        from mavsdk.plugins.telemetry import FixType

        return (g.num_satellites, FixType(int(g.fix_type)).name)

    async def battery(self):
        b = await self.tel.battery()
        return (b.voltage_v, b.remaining_percent)

    # PX4's other action and offboard calls (goto, body-frame velocity).
    async def home(self):
        h = await self.tel.home()
        return (h.latitude_deg, h.longitude_deg, h.absolute_altitude_m)

    async def heading(self):
        return (await self.tel.heading()).heading_deg

    async def velocity_ned(self):
        v = (await self.tel.position_velocity_ned()).velocity
        return (v.north_m_s, v.east_m_s, v.down_m_s)

    async def goto_location(self, lat, lon, alt_amsl, yaw_deg):
        await self.act.goto_location(lat, lon, alt_amsl, yaw_deg)

    async def do_orbit(self, radius, velocity, facing_centre, lat, lon, alt_amsl):
        from mavsdk.plugins.action import OrbitYawBehavior

        yaw = OrbitYawBehavior.HOLD_FRONT_TO_CIRCLE_CENTER if facing_centre else OrbitYawBehavior.HOLD_INITIAL_HEADING
        await self.act.do_orbit(radius, velocity, yaw, lat, lon, alt_amsl)

    async def set_velocity_body(self, forward, right, down, yawspeed_deg):
        from mavsdk.plugins.offboard import VelocityBodyYawspeed

        await self.off.set_velocity_body(VelocityBodyYawspeed(forward, right, down, yawspeed_deg))

    async def upload_geofence(self, points, inclusion=True):
        """An inclusion (or exclusion) polygon of (lat, lon) points."""
        from mavsdk.asyncio.plugins.geofence import GeofenceAsync
        from mavsdk.plugins.geofence import FenceType, GeofenceData, Point, Polygon

        kind = FenceType.INCLUSION if inclusion else FenceType.EXCLUSION
        polygon = Polygon([Point(lat, lon) for lat, lon in points], kind)
        await GeofenceAsync(self.system).upload_geofence(GeofenceData([polygon], []))

    async def upload_rally_points(self, points):
        """Rally points (lat, lon, alt above home) through mission_raw, as a QGC .plan import."""
        from mavsdk.asyncio.plugins.mission_raw import MissionRawAsync
        from mavsdk.plugins.mission_raw import MissionItem

        await MissionRawAsync(self.system).upload_rally_points(rally_items(MissionItem, points))

    async def set_param_int(self, name, value):
        from mavsdk.asyncio.plugins.param import ParamAsync

        await ParamAsync(self.system).set_param_int(name, value)

    async def get_param_int(self, name):
        from mavsdk.asyncio.plugins.param import ParamAsync

        return await ParamAsync(self.system).get_param_int(name)

    async def inject_failure(self, unit, kind, instance):
        """`failure.inject` by the enums' names (e.g. "SENSOR_GPS", "OFF")."""
        from mavsdk.asyncio.plugins.failure import FailureAsync
        from mavsdk.plugins.failure import FailureType, FailureUnit

        await FailureAsync(self.system).inject(FailureUnit[unit], FailureType[kind], instance)

    async def gps_fix(self):
        g = await self.tel.gps_info()
        return (g.num_satellites, g.fix_type.name)

    async def manual_input(self, x, y, z, r):
        from mavsdk.asyncio.plugins.manual_control import ManualControlAsync

        if getattr(self, "manual", None) is None:
            self.manual = ManualControlAsync(self.system)
        await self.manual.set_manual_control_input(x, y, z, r)

    async def start_position_control(self):
        await self.manual.start_position_control()

    def _follow(self):
        from mavsdk.asyncio.plugins.follow_me import FollowMeAsync

        if getattr(self, "follow", None) is None:
            self.follow = FollowMeAsync(self.system)
        return self.follow

    async def follow_me_config(self, height, distance, angle_deg):
        from mavsdk.plugins.follow_me import Config

        await self._follow().set_config(Config(height, distance, 0.1, Config.FollowAltitudeMode.CONSTANT, 5.0, angle_deg))

    async def follow_me_start(self):
        await self._follow().start()

    async def follow_me_stop(self):
        await self._follow().stop()

    async def follow_me_target(self, lat, lon, alt, vn, ve):
        from mavsdk.plugins.follow_me import TargetLocation

        await self._follow().set_target_location(TargetLocation(lat, lon, alt, vn, ve, 0.0))

    def _ftp(self):
        """One ftp plugin a connection (a plugin made and dropped a call can hang MAVSDK 4.1's
        teardown)."""
        from mavsdk.asyncio.plugins.ftp import FtpAsync

        if getattr(self, "ftp", None) is None:
            self.ftp = FtpAsync(self.system)
        return self.ftp

    async def ftp_list(self, path):
        data = await self._ftp().list_directory(path)
        return sorted((e.name, e.entry_type.name, e.size_bytes) for e in data.entries)

    async def ftp_download(self, remote, local_dir, burst):
        async for _ in self._ftp().download(remote, local_dir, burst):
            pass

    async def ftp_upload(self, local, remote_dir):
        async for _ in self._ftp().upload(local, remote_dir):
            pass

    async def ftp_identical(self, local, remote):
        return await self._ftp().are_files_identical(local, remote)

    async def ftp_remove_file(self, path):
        await self._ftp().remove_file(path)

    async def ftp_create_directory(self, path):
        await self._ftp().create_directory(path)

    def _logs(self):
        """One log_files plugin a connection (as `_ftp`)."""
        from mavsdk.asyncio.plugins.log_files import LogFilesAsync

        if getattr(self, "logs", None) is None:
            self.logs = LogFilesAsync(self.system)
        return self.logs

    async def log_entries(self):
        """The vehicle's logs ([] when it says it has none: NO_LOGFILES)."""
        try:
            return list(await self._logs().get_entries())
        except Exception as e:  # the native form's LogFilesError
            if "NO_LOGFILES" in str(e).upper().replace(" ", "_"):
                return []
            raise

    async def log_download(self, entry, path):
        async for _ in self._logs().download_log_file(entry, path):
            pass

    async def log_erase(self):
        await self._logs().erase_all_log_files()

    async def log_stream(self, seconds):
        """Streams the vehicle's log (MAV_CMD_LOGGING_START) for `seconds`: the ULog messages
        as received, decoded from MAVSDK's base64."""
        import base64

        from mavsdk.asyncio.plugins.log_streaming import LogStreamingAsync

        if getattr(self, "stream", None) is None:
            self.stream = LogStreamingAsync(self.system)
        return await _collect_stream(
            self.stream.start_log_streaming, self.stream.subscribe_log_streaming_raw,
            self.stream.stop_log_streaming, seconds, base64)


class Grpc:
    """`mavsdk-grpc`: System(port=...).connect(system_address=...), async generators."""

    name = "mavsdk-grpc"

    async def connect(self, client_port):
        from mavsdk_grpc import System

        self.drone = System(port=free_udp_port())
        await self.drone.connect(system_address=f"udpin://127.0.0.1:{client_port}")

        async def connected():
            async for s in self.drone.core.connection_state():
                return s.is_connected

        await wait_until(connected, 15, "connected")

    async def _first(self, gen):
        async for x in gen:
            return x

    async def system_id(self):
        info = await self.drone.info.get_identification()
        return info  # not comparable across forms; kept for symmetry

    async def armed(self):
        return await self._first(self.drone.telemetry.armed())

    async def flight_mode(self):
        return (await self._first(self.drone.telemetry.flight_mode())).name

    async def landed_state(self):
        return (await self._first(self.drone.telemetry.landed_state())).name

    async def position_ned(self):
        p = (await self._first(self.drone.telemetry.position_velocity_ned())).position
        return (p.north_m, p.east_m, p.down_m)

    async def attitude_euler(self):
        e = await self._first(self.drone.telemetry.attitude_euler())
        return (e.roll_deg, e.pitch_deg, e.yaw_deg)

    async def health(self):
        h = await self._first(self.drone.telemetry.health())
        return {k: getattr(h, k) for k in ("is_gyrometer_calibration_ok", "is_accelerometer_calibration_ok", "is_magnetometer_calibration_ok", "is_local_position_ok", "is_global_position_ok", "is_home_position_ok", "is_armable")}

    async def arm(self):
        await self.drone.action.arm()

    async def takeoff(self):
        await self.drone.action.takeoff()

    async def land(self):
        await self.drone.action.land()

    async def set_attitude(self, roll_deg, pitch_deg, yaw_deg, thrust):
        from mavsdk_grpc.offboard import Attitude

        await self.drone.offboard.set_attitude(Attitude(roll_deg, pitch_deg, yaw_deg, thrust))

    async def set_position_ned(self, n, e, d, yaw_deg):
        from mavsdk_grpc.offboard import PositionNedYaw

        await self.drone.offboard.set_position_ned(PositionNedYaw(n, e, d, yaw_deg))

    async def offboard_start(self):
        await self.drone.offboard.start()

    async def offboard_stop(self):
        await self.drone.offboard.stop()

    async def close(self):
        # Stops the bundled mavsdk_server.
        self.drone.__del__()

    # Missions, return to launch, GPS, battery.
    async def upload_mission(self, points, speed):
        from mavsdk_grpc.mission import MissionItem, MissionPlan

        nan = float("nan")
        items = [
            MissionItem(lat, lon, alt, speed, True, nan, nan, MissionItem.CameraAction.NONE, nan, nan,
                        0.5, nan, nan, MissionItem.VehicleAction.NONE)
            for lat, lon, alt in points
        ]
        await self.drone.mission.upload_mission(MissionPlan(items))

    async def download_mission(self):
        plan = await self.drone.mission.download_mission()
        return [(i.latitude_deg, i.longitude_deg, i.relative_altitude_m) for i in plan.mission_items]

    async def start_mission(self):
        await self.drone.mission.start_mission()

    async def mission_finished(self):
        return await self.drone.mission.is_mission_finished()

    async def mission_progress(self):
        p = await self._first(self.drone.mission.mission_progress())
        return (p.current, p.total)

    async def set_rtl_altitude(self, metres):
        await self.drone.action.set_return_to_launch_altitude(metres)

    async def return_to_launch(self):
        await self.drone.action.return_to_launch()

    async def gps_info(self):
        g = await self._first(self.drone.telemetry.gps_info())
        return (g.num_satellites, g.fix_type.name)

    async def battery(self):
        b = await self._first(self.drone.telemetry.battery())
        return (b.voltage_v, b.remaining_percent)

    # PX4's other action and offboard calls (goto, body-frame velocity).
    async def home(self):
        h = await self._first(self.drone.telemetry.home())
        return (h.latitude_deg, h.longitude_deg, h.absolute_altitude_m)

    async def heading(self):
        return (await self._first(self.drone.telemetry.heading())).heading_deg

    async def velocity_ned(self):
        v = (await self._first(self.drone.telemetry.position_velocity_ned())).velocity
        return (v.north_m_s, v.east_m_s, v.down_m_s)

    async def goto_location(self, lat, lon, alt_amsl, yaw_deg):
        await self.drone.action.goto_location(lat, lon, alt_amsl, yaw_deg)

    async def do_orbit(self, radius, velocity, facing_centre, lat, lon, alt_amsl):
        from mavsdk_grpc.action import OrbitYawBehavior

        yaw = OrbitYawBehavior.HOLD_FRONT_TO_CIRCLE_CENTER if facing_centre else OrbitYawBehavior.HOLD_INITIAL_HEADING
        await self.drone.action.do_orbit(radius, velocity, yaw, lat, lon, alt_amsl)

    async def set_velocity_body(self, forward, right, down, yawspeed_deg):
        from mavsdk_grpc.offboard import VelocityBodyYawspeed

        await self.drone.offboard.set_velocity_body(VelocityBodyYawspeed(forward, right, down, yawspeed_deg))

    async def upload_geofence(self, points, inclusion=True):
        from mavsdk_grpc.geofence import FenceType, GeofenceData, Point, Polygon

        kind = FenceType.INCLUSION if inclusion else FenceType.EXCLUSION
        polygon = Polygon([Point(lat, lon) for lat, lon in points], kind)
        await self.drone.geofence.upload_geofence(GeofenceData([polygon], []))

    async def upload_rally_points(self, points):
        from mavsdk_grpc.mission_raw import MissionItem

        await self.drone.mission_raw.upload_rally_points(rally_items(MissionItem, points))

    async def set_param_int(self, name, value):
        await self.drone.param.set_param_int(name, value)

    async def get_param_int(self, name):
        return await self.drone.param.get_param_int(name)

    async def inject_failure(self, unit, kind, instance):
        from mavsdk_grpc.failure import FailureType, FailureUnit

        await self.drone.failure.inject(FailureUnit[unit], FailureType[kind], instance)

    async def gps_fix(self):
        g = await self._first(self.drone.telemetry.gps_info())
        return (g.num_satellites, g.fix_type.name)

    async def manual_input(self, x, y, z, r):
        await self.drone.manual_control.set_manual_control_input(x, y, z, r)

    async def start_position_control(self):
        await self.drone.manual_control.start_position_control()

    async def follow_me_config(self, height, distance, angle_deg):
        from mavsdk_grpc.follow_me import Config

        await self.drone.follow_me.set_config(Config(height, distance, 0.1, Config.FollowAltitudeMode.CONSTANT, 5.0, angle_deg))

    async def follow_me_start(self):
        await self.drone.follow_me.start()

    async def follow_me_stop(self):
        await self.drone.follow_me.stop()

    async def follow_me_target(self, lat, lon, alt, vn, ve):
        from mavsdk_grpc.follow_me import TargetLocation

        await self.drone.follow_me.set_target_location(TargetLocation(lat, lon, alt, vn, ve, 0.0))

    async def ftp_list(self, path):
        data = await self.drone.ftp.list_directory(path)
        return sorted((e.name, e.entry_type.name, e.size_bytes) for e in data.entries)

    async def ftp_download(self, remote, local_dir, burst):
        async for _ in self.drone.ftp.download(remote, local_dir, burst):
            pass

    async def ftp_upload(self, local, remote_dir):
        async for _ in self.drone.ftp.upload(local, remote_dir):
            pass

    async def ftp_identical(self, local, remote):
        return await self.drone.ftp.are_files_identical(local, remote)

    async def ftp_remove_file(self, path):
        await self.drone.ftp.remove_file(path)

    async def ftp_create_directory(self, path):
        await self.drone.ftp.create_directory(path)

    async def log_entries(self):
        from mavsdk_grpc.log_files import LogFilesError

        try:
            return list(await self.drone.log_files.get_entries())
        except LogFilesError as e:
            if e._result.result.name == "NO_LOGFILES":
                return []
            raise

    async def log_download(self, entry, path):
        async for _ in self.drone.log_files.download_log_file(entry, path):
            pass

    async def log_erase(self):
        await self.drone.log_files.erase_all_log_files()

    async def log_stream(self, seconds):
        import base64

        ls = self.drone.log_streaming
        return await _collect_stream(ls.start_log_streaming, ls.log_streaming_raw,
                                     ls.stop_log_streaming, seconds, base64)


async def _collect_stream(start, subscribe, stop, seconds, base64):
    """Subscribes, starts the stream, keeps what comes for `seconds`, stops; the bytes."""
    parts = []

    async def collect():
        async for raw in subscribe():
            parts.append(base64.b64decode(raw.data_base64))

    task = asyncio.create_task(collect())
    await asyncio.sleep(0.5)
    await start()
    await asyncio.sleep(seconds)
    await stop()
    task.cancel()
    return b"".join(parts)


def rally_items(MissionItem, points):
    """NAV_RALLY_POINT items (frame GLOBAL_RELATIVE_ALT_INT, mission type RALLY) of (lat, lon,
    alt above home), in either form's mission_raw MissionItem."""
    return [MissionItem(i, 6, 5100, 0, 1, 0.0, 0.0, 0.0, 0.0, int(round(lat * 1e7)), int(round(lon * 1e7)), alt, 2)
            for i, (lat, lon, alt) in enumerate(points)]


def action_result(error):
    """The result name (e.g. COMMAND_DENIED) of either form's ActionError."""
    r = getattr(error, "result", None) or getattr(error, "_result", None)
    return getattr(r, "result", r).name


def distance(a, b):
    return math.sqrt(sum((x - y) ** 2 for x, y in zip(a, b)))
