"""The view in a real browser (headless Chromium): `vehicle-sim --count 10 --view` with two
vehicles flown by MAVSDK and pymavlink, a swarm of 100, and the replay of a demo `.tlog`. Every
assertion reads the page itself (`window.zuoView`, the DOM, screenshots)."""

import asyncio
import bisect
import socket
import subprocess
import threading
import time

from pymavlink import mavutil

import browser
from conftest import binary, free_udp_run, read_view_url, stop_process
from mavsdk_adapters import Native, wait_until
from test_swarm import _eq, _near_z, _pymavlink_takeoff

MAV = mavutil.mavlink


class Recorder(threading.Thread):
    """A pymavlink peer of vehicle `sysid` (at `port`) recording its LOCAL_POSITION_NED:
    (time_boot_ms, north, east, down)."""

    def __init__(self, port, sysid):
        super().__init__(daemon=True)
        self.port, self.sysid = port, sysid
        self.samples = []
        self.lock = threading.Lock()
        self.stop = threading.Event()
        self.start()

    def run(self):
        m = mavutil.mavlink_connection(f"udpout:127.0.0.1:{self.port}", source_system=240 + self.sysid % 10)
        last_beat = 0.0
        beats = 0
        while not self.stop.is_set():
            now = time.time()
            if beats < 2 or now - last_beat > 1.0:
                m.mav.heartbeat_send(MAV.MAV_TYPE_GCS, MAV.MAV_AUTOPILOT_INVALID, 0, 0, 0)
                last_beat, beats = now, beats + 1
            p = m.recv_match(type="LOCAL_POSITION_NED", blocking=True, timeout=0.2)
            if p is not None and p.get_srcSystem() == self.sysid:
                with self.lock:
                    self.samples.append((p.time_boot_ms, p.x, p.y, p.z))
        m.close()

    def at(self, t_s):
        """(north, east, down) interpolated at the vehicle's time `t_s`, if recorded around it."""
        ms = t_s * 1000.0
        with self.lock:
            s = list(self.samples)
        i = bisect.bisect_left([x[0] for x in s], ms)
        if i == 0 or i >= len(s):
            return None
        (t0, *a), (t1, *b) = s[i - 1], s[i]
        if t1 - t0 > 200:
            return None
        w = (ms - t0) / (t1 - t0) if t1 > t0 else 0.0
        return [a[k] + w * (b[k] - a[k]) for k in range(3)]


def _start(args, log):
    proc = subprocess.Popen(args, stdout=subprocess.PIPE, stderr=log, text=True)
    try:
        return proc, read_view_url(proc)
    except Exception:
        proc.kill()
        raise


def _start_swarm(tmp_path, count, *extra):
    """`vehicle-sim --count N --view` on runs of free ports: (process, URL, bind base, remote
    base, log)."""
    base, remote_base = free_udp_run(count), free_udp_run(count)
    log = open(tmp_path / "vehicle-sim.log", "w")
    proc, url = _start(
        [str(binary("vehicle-sim")), "--count", str(count), "--bind", f"127.0.0.1:{base}",
         "--no-default-remotes", "--remote-base-port", str(remote_base), "--data-dir", "none",
         "--view", "127.0.0.1:0", *extra], log)
    return proc, url, base, remote_base, log


def _shown(driver):
    return {v["id"]: v for v in driver.execute_script("return window.zuoView.shown()")}


def _agrees(recorder, v, tol=0.1):
    """The page's local position of `v` against the telemetry at the same vehicle time."""
    ned = recorder.at(v["t"])
    if ned is None:
        return None
    page = (v["y"], v["x"], -v["z"])  # ENU -> NED
    err = max(abs(page[k] - ned[k]) for k in range(3))
    assert err < tol, f"system {v['id']} at t = {v['t']}: page {page} vs telemetry {ned} ({err:.3f} m)"
    return err


def _screen_xy(layout, canvas, x, y):
    left, top, _, _ = layout[canvas]
    return (left + x) * layout["dpr"], (top + y) * layout["dpr"]


def test_ten_vehicles_live_two_flown_by_real_clients_agree_with_their_telemetry(tmp_path):
    count = 10
    proc, url, base, remote_base, log = _start_swarm(tmp_path, count)
    driver = None
    recorders = [Recorder(base + 3, 4), Recorder(base + 7, 8)]
    try:
        assert url.startswith("http://127.0.0.1:"), url
        driver = browser.chromium(tmp_path)
        driver.get(url)
        browser.wait_for(driver, "return window.zuoView && window.zuoView.shown().length == 10", 15, "ten vehicles drawn")
        rows = driver.execute_script("return document.querySelectorAll('#vehicles .row').length")
        assert rows == count, rows
        assert driver.execute_script("return window.zuoView.mode()") == "live"

        result = {}
        t = threading.Thread(target=_pymavlink_takeoff, args=(remote_base + 7, 8, result))
        t.start()

        async def mavsdk_flies_vehicle_3():
            d = Native()
            await d.connect(remote_base + 3)
            try:
                await wait_until(lambda: _eq(d.landed_state(), "ON_GROUND"), 10, "on the ground")
                await d.arm()
                await d.set_position_ned(0.0, 0.0, -2.0, 90.0)
                await d.offboard_start()
                await wait_until(lambda: _near_z(d.position_ned(), -2.0, 0.2), 20, "2 m up")
                # East 4 m: the move the screenshots must show.
                await d.set_position_ned(0.0, 4.0, -2.0, 90.0)
                await asyncio.sleep(1.0)
                checks.append(_compare_and_shoot(driver, recorders, tmp_path))
                await asyncio.sleep(3.0)
                await d.offboard_stop()
            finally:
                await d.close()

        checks = []
        asyncio.run(asyncio.wait_for(mavsdk_flies_vehicle_3(), 90))
        t.join(timeout=40)
        assert "error" not in result, result
        assert result.get("altitude", 0.0) >= 2.0, result
        moved, errors = checks[0]
        assert moved >= 3, f"the flown vehicle's marker moved {moved:.1f} px in 1 s"
        assert len(errors) >= 6, f"compared {len(errors)} times"

        shown = _shown(driver)
        armed = sorted(k for k, v in shown.items() if v["armed"])
        assert armed == [4, 8], f"the page shows armed: {armed}"
    finally:
        for r in recorders:
            r.stop.set()
        if driver is not None:
            driver.quit()
        code = stop_process(proc)
        log.close()
    assert code == 0, (tmp_path / "vehicle-sim.log").read_text()[-3000:]


def _compare_and_shoot(driver, recorders, tmp_path):
    """While vehicle 4 flies east: the page's positions of 4 and 8 against their telemetry, and
    two screenshots a second apart that differ where 4 moved and not where 1 stands."""
    errors = []
    a_img, a = browser.screenshot(driver), _shown(driver)
    for _ in range(5):
        time.sleep(0.2)
        shown = _shown(driver)
        time.sleep(0.15)  # the telemetry after the page's moment has arrived
        for rec in recorders:
            e = _agrees(rec, shown[rec.sysid])
            if e is not None:
                errors.append(e)
    b_img, b = browser.screenshot(driver), _shown(driver)
    layout = driver.execute_script("return window.zuoView.layout()")
    moved = ((b[4]["px"] - a[4]["px"]) ** 2 + (b[4]["py"] - a[4]["py"]) ** 2) ** 0.5
    for v in (a[4], b[4]):
        x, y = _screen_xy(layout, "map", v["px"], v["py"])
        assert browser.changed_near(a_img, b_img, x, y) > 0, f"no change where system 4 was at ({x:.0f}, {y:.0f})"
    x, y = _screen_xy(layout, "map", b[1]["px"], b[1]["py"])
    assert browser.changed_near(a_img, b_img, x, y) == 0, "system 1 stood still but its marker changed"
    a_img.save(tmp_path / "a.png")
    b_img.save(tmp_path / "b.png")
    return moved, errors


def test_a_hundred_vehicles_are_all_shown_and_legible(tmp_path):
    count = 100
    proc, url, base, _, log = _start_swarm(tmp_path, count, "--spacing", "3")
    driver = None
    gcs = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        gcs.bind(("127.0.0.1", 0))
        link = MAV.MAVLink(None, srcSystem=250, srcComponent=190)

        def send(k, msg):
            gcs.sendto(msg.pack(link), ("127.0.0.1", base + k))

        hb = MAV.MAVLink_heartbeat_message(MAV.MAV_TYPE_GCS, MAV.MAV_AUTOPILOT_INVALID, 0, 0, 0, 3)
        for k in range(count):
            send(k, hb)
            send(k, hb)
            send(k, MAV.MAVLink_command_long_message(k + 1, 1, MAV.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0))
            # Take-off heights in waves (AMSL: home is 488 m): the side view shows them.
            up = 3.0 + 2.0 * abs(((k % 20) - 10) / 10.0) * 2.0
            send(k, MAV.MAVLink_command_long_message(k + 1, 1, MAV.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, float("nan"), float("nan"), 488.0 + up))
        driver = browser.chromium(tmp_path, 1400, 860)
        driver.get(url)
        browser.wait_for(driver, "return window.zuoView && window.zuoView.shown().length == 100", 20, "a hundred vehicles drawn")
        driver.execute_script("window.zuoView.select(51)")
        browser.wait_for(
            driver, "return window.zuoView.shown().filter(v => v.armed && v.up > 2.5).length == 100", 30,
            "all hundred armed and climbing on the page")
        rows = driver.execute_script("return document.querySelectorAll('#vehicles .row').length")
        assert rows == count, rows
        ids = sorted(_shown(driver))
        assert ids == list(range(1, count + 1)), ids[:5]
        time.sleep(1.0)
        browser.keep(browser.screenshot(driver), "swarm-100.png")
    finally:
        gcs.close()
        if driver is not None:
            driver.quit()
        code = stop_process(proc)
        log.close()
    assert code == 0, (tmp_path / "vehicle-sim.log").read_text()[-3000:]


def test_the_demo_tlog_replays_with_its_reference_and_agrees_with_pymavlink(tmp_path):
    demo = subprocess.run(
        [str(binary("offboard")), "demo", "--setpoint", "rotor-speed", "--report", str(tmp_path / "demo")],
        capture_output=True, text=True, timeout=120)
    assert demo.returncode == 0, demo.stderr[-3000:]
    tlog = next((tmp_path / "demo").glob("*.tlog"))
    # pymavlink reads the same file on its own: LOCAL_POSITION_NED by time_boot_ms.
    positions = {}
    first_ms = None
    m = mavutil.mavlink_connection(str(tlog))
    while True:
        msg = m.recv_match(type="LOCAL_POSITION_NED")
        if msg is None:
            break
        if msg.get_srcSystem() == 1:
            positions[msg.time_boot_ms] = (msg.x, msg.y, msg.z)
            first_ms = msg.time_boot_ms if first_ms is None else first_ms
    assert len(positions) > 1000, len(positions)

    log = open(tmp_path / "view.log", "w")
    proc, url = _start([str(binary("vehicle-sim")), "view", str(tlog), "--view", "127.0.0.1:0"], log)
    driver = None
    try:
        driver = browser.chromium(tmp_path)
        driver.get(url)
        duration = browser.wait_for(driver, "return window.zuoView.duration()", 15, "the replay loaded")
        assert 65 < duration < 90, duration
        # Playing: the shown time advances about a second a second.
        t0 = driver.execute_script("return window.zuoView.time()")
        time.sleep(1.0)
        t1 = driver.execute_script("return window.zuoView.time()")
        assert 0.5 < t1 - t0 < 2.0, (t0, t1)
        for t in (12.0, 30.0, 45.0, 60.0, 70.0):
            driver.execute_script(f"window.zuoView.seek({t})")
            v = _shown(driver)[1]
            ned = positions[round(v["t"] * 1000)]
            page = (v["y"], v["x"], -v["z"])
            err = max(abs(page[k] - ned[k]) for k in range(3))
            assert err < 0.1, (t, page, ned)
            assert abs((v["t"] - first_ms / 1000.0) - t) < 0.06, (v["t"], t)
        assert v["reference"] > 100, "the offboard's reference is drawn"
        assert v["trail"] > 100, "the flown path is drawn"
        # Two moments a second apart differ where the vehicle moved.
        driver.execute_script("window.zuoView.seek(30)")
        time.sleep(0.3)
        a_img, a = browser.screenshot(driver), _shown(driver)[1]
        driver.execute_script("window.zuoView.seek(31)")
        time.sleep(0.3)
        b_img, b = browser.screenshot(driver), _shown(driver)[1]
        layout = driver.execute_script("return window.zuoView.layout()")
        assert ((a["px"] - b["px"]) ** 2 + (a["py"] - b["py"]) ** 2) ** 0.5 > 3
        for v in (a, b):
            x, y = _screen_xy(layout, "map", v["px"], v["py"])
            assert browser.changed_near(a_img, b_img, x, y) > 0
        driver.execute_script("window.zuoView.seek(68)")
        time.sleep(0.3)
        browser.keep(browser.screenshot(driver), "rectangle.png")
    finally:
        if driver is not None:
            driver.quit()
        stop_process(proc)
        log.close()


def test_a_file_that_is_no_tlog_is_refused_with_its_name(tmp_path):
    bad = tmp_path / "notes.tlog"
    bad.write_bytes(b"this is not a telemetry log\n" * 10)
    out = subprocess.run([str(binary("vehicle-sim")), "view", str(bad)], capture_output=True, text=True, timeout=20)
    assert out.returncode != 0
    assert "notes.tlog" in out.stderr and "no vehicle position" in out.stderr, out.stderr


def _replay_json(tmp_path, tlog):
    """`vehicle-sim view TLOG`'s timeline, as the page fetches it."""
    import json
    import urllib.request

    log = open(tmp_path / f"view-{tlog.stem}.log", "w")
    proc, url = _start([str(binary("vehicle-sim")), "view", str(tlog), "--view", "127.0.0.1:0"], log)
    try:
        with urllib.request.urlopen(url + "info", timeout=10) as r:
            info = json.load(r)
        with urllib.request.urlopen(url + "replay.json", timeout=20) as r:
            return info, json.load(r)
    finally:
        stop_process(proc)
        log.close()


def test_mavproxys_tlog_and_the_vehicles_own_replay_the_same_flight(make_vehicle, tmp_path):
    from conftest import run_mavproxy

    own = tmp_path / "vehicle.tlog"
    theirs = tmp_path / "mavproxy.tlog"
    vehicle = make_vehicle(extra=("--tlog", str(own)))
    script = [
        (3.0, "mode"),
        (2.5, "arm throttle"),
        (2.0, "long DO_SET_MODE 29 4 2"),  # AUTO.TAKEOFF: up to MIS_TAKEOFF_ALT
        (6.0, "status"),
        (0.5, "exit"),
    ]
    out = run_mavproxy(vehicle, tmp_path, script, extra=(f"--logfile={theirs}",))
    assert "ARMED" in out, out[-2000:]
    assert vehicle.stop() == 0, vehicle.log()[-2000:]
    flights = {}
    for name, tlog in (("mavproxy", theirs), ("vehicle-sim", own)):
        info, r = _replay_json(tmp_path, tlog)
        assert info == {"mode": "replay", "file": tlog.name}, info
        shown = [v for f in r["frames"] for v in f["vehicles"]]
        assert {v["id"] for v in shown} == {1}, f"{name}: only the vehicle, not MAVProxy"
        modes = {v["mode"] for v in shown}
        assert {"LOITER", "TAKEOFF"} <= modes, (name, modes)
        assert any(v["armed"] for v in shown), name
        top = max(v["pos"][2] for v in shown)
        assert top > 2.0, (name, top)
        times = [f["t"] for f in r["frames"]]
        assert times == sorted(times) and r["duration"] > 8, (name, r["duration"])
        flights[name] = top
    assert abs(flights["mavproxy"] - flights["vehicle-sim"]) < 0.2, flights
