#!/usr/bin/env python3
"""The swarm figures of the README, measured from outside as users run the binaries.

    .venv/bin/python tools/swarm_check.py vehicles   # 100 vehicles in one vehicle-sim, 60 s
    .venv/bin/python tools/swarm_check.py offboard   # one offboard flying 100 of them

`vehicles`: `vehicle-sim --count 100` (release build) with the default streams going to a
listener on each of a sample of vehicles, while a MAVSDK script flies vehicle 57 offboard and the
others idle on the ground. Reports, over the measured window: every sampled vehicle's simulated
clock against the wall clock (from its ODOMETRY time stamps), its HEARTBEAT and ODOMETRY rates,
and vehicle-sim's total CPU (from /proc). Exit 1 if a target is missed (clock within 0.1 %,
HEARTBEAT 1 Hz +-10 %, ODOMETRY 100 Hz +-5 %, CPU <= 1 core).

`offboard`: `vehicle-sim --count 100` and `offboard fly --swarm 100` in real time (each its own
rectangle from where it stands; the vehicles start 2 m apart), then the same in lockstep: the
worst control-period jitter p99 (target <= 2 ms), and whether every lockstep flight's figures
equal a single lockstep flight's.

Needs `cargo build --release -p vehicle-sim -p offboard` and the test venv (./test.sh makes it).
"""

import argparse
import asyncio
import json
import os
import selectors
import socket
import struct
import subprocess
import sys
import threading
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
BIN = ROOT / "target" / "release"
sys.path.insert(0, str(ROOT / "tests" / "python"))

HEARTBEAT, ODOMETRY = 0, 331


def frames(datagram):
    """(message id, payload) of every MAVLink frame in a datagram (v1 and v2)."""
    i = 0
    while i < len(datagram):
        magic = datagram[i]
        if magic == 0xFD and i + 10 <= len(datagram):
            n, incompat = datagram[i + 1], datagram[i + 2]
            msgid = datagram[i + 7] | datagram[i + 8] << 8 | datagram[i + 9] << 16
            yield msgid, datagram[i + 10:i + 10 + n]
            i += 12 + n + (13 if incompat & 1 else 0)
        elif magic == 0xFE and i + 6 <= len(datagram):
            n = datagram[i + 1]
            yield datagram[i + 5], datagram[i + 6:i + 6 + n]
            i += 8 + n
        else:
            i += 1


def cpu_seconds(pid):
    f = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(f[11]) + int(f[12])) / os.sysconf("SC_CLK_TCK")


def start_swarm(count, base, remote_base, extra=()):
    proc = subprocess.Popen(
        [str(BIN / "vehicle-sim"), "--count", str(count), "--bind", f"127.0.0.1:{base}", "--data-dir", "none",
         "--no-default-remotes", "--remote-base-port", str(remote_base), *extra],
        stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
    )
    time.sleep(1.0)
    if proc.poll() is not None:
        sys.exit(f"vehicle-sim exited: {proc.stderr.read()[-2000:]}")
    return proc


def stop(proc):
    proc.send_signal(2)
    try:
        proc.wait(timeout=20)
    except subprocess.TimeoutExpired:
        proc.kill()


class Listener(threading.Thread):
    """Counts HEARTBEAT and ODOMETRY per vehicle and keeps ODOMETRY's first and last stamps
    (with the wall time they arrived) inside the measured window."""

    def __init__(self, ports):
        super().__init__(daemon=True)
        self.sel = selectors.DefaultSelector()
        for k, port in ports.items():
            s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
            s.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 20)
            s.bind(("127.0.0.1", port))
            s.setblocking(False)
            self.sel.register(s, selectors.EVENT_READ, k)
        self.counting = False
        self.done = False
        self.stats = {k: {"hb": 0, "odo": 0, "first": None, "last": None} for k in ports}

    def run(self):
        while not self.done:
            for key, _ in self.sel.select(timeout=0.2):
                try:
                    data = key.fileobj.recv(65536)
                except BlockingIOError:
                    continue
                now = time.monotonic()
                if not self.counting:
                    continue
                st = self.stats[key.data]
                for msgid, payload in frames(data):
                    if msgid == HEARTBEAT:
                        st["hb"] += 1
                    elif msgid == ODOMETRY:
                        st["odo"] += 1
                        stamp = struct.unpack_from("<Q", payload.ljust(8, b"\0"))[0] * 1e-6
                        if st["first"] is None:
                            st["first"] = (now, stamp)
                        st["last"] = (now, stamp)


def fly_with_mavsdk(port, seconds, result):
    """MAVSDK (native) flies one vehicle offboard: a 4 m square at 3 m, for `seconds`."""
    from mavsdk_adapters import Native, wait_until

    async def flight():
        d = Native()
        await d.connect(port)
        try:
            result["system_id"] = await d.system_id()
            await d.arm()
            await d.set_position_ned(0.0, 0.0, -3.0, 0.0)
            await d.offboard_start()
            corners = [(0, 0), (4, 0), (4, 4), (0, 4)]
            t_end = time.time() + seconds
            i = 0
            while time.time() < t_end:
                n, e = corners[i % 4]
                await d.set_position_ned(float(n), float(e), -3.0, 0.0)
                await asyncio.sleep(2.5)
                i += 1
            p = await d.position_ned()
            result["corners"] = i
            result["altitude"] = -p[2]
            await d.offboard_stop()
            await d.land()
        finally:
            await d.close()

    try:
        asyncio.run(asyncio.wait_for(flight(), seconds + 60))
    except Exception as e:
        result["error"] = repr(e)


def vehicles(a):
    base, remote_base = a.bind_base, a.remote_base
    sample = [k for k in range(0, a.count, max(1, a.count // a.sample)) if k != a.fly][: a.sample]
    listener = Listener({k: remote_base + k for k in sample})
    listener.start()
    proc = start_swarm(a.count, base, remote_base)
    flown = {}
    pilot = threading.Thread(target=fly_with_mavsdk, args=(remote_base + a.fly, a.seconds + a.warmup, flown))
    pilot.start()
    time.sleep(a.warmup)
    listener.counting = True
    c0, w0 = cpu_seconds(proc.pid), time.monotonic()
    time.sleep(a.seconds)
    c1, w1 = cpu_seconds(proc.pid), time.monotonic()
    listener.counting = False
    pilot.join(timeout=120)
    listener.done = True
    stop(proc)
    wall = w1 - w0
    cpu = (c1 - c0) / wall
    ok = cpu <= 1.0
    print(f"vehicle-sim --count {a.count}: {wall:.1f} s measured, CPU {cpu * 100:.1f} % of one core (target <= 100 %)")
    print(f"vehicle {a.fly} flown by MAVSDK offboard: {flown}")
    ok &= "error" not in flown and flown.get("altitude", 0) > 2.5
    print("instance  clock vs wall [%]  HEARTBEAT [Hz]  ODOMETRY [Hz]")
    worst = {"clock": 0.0, "hb": 0.0, "odo": 0.0}
    for k, st in listener.stats.items():
        if st["first"] is None or st["last"] is None:
            print(f"{k:8}  no ODOMETRY")
            ok = False
            continue
        (wa, sa), (wb, sb) = st["first"], st["last"]
        clock = ((sb - sa) / (wb - wa) - 1.0) * 100 if wb > wa else float("nan")
        hb, odo = st["hb"] / wall, st["odo"] / wall
        print(f"{k:8}  {clock:+17.3f}  {hb:14.2f}  {odo:13.1f}")
        worst["clock"] = max(worst["clock"], abs(clock))
        worst["hb"] = max(worst["hb"], abs(hb - 1.0))
        worst["odo"] = max(worst["odo"], abs(odo - 100.0) / 100.0)
        ok &= abs(clock) <= 0.1 and abs(hb - 1.0) <= 0.1 and abs(odo - 100.0) <= 5.0
    print(f"worst: clock {worst['clock']:.3f} % (<= 0.1), HEARTBEAT {worst['hb'] * 100:.1f} % off 1 Hz (<= 10), "
          f"ODOMETRY {worst['odo'] * 100:.2f} % off 100 Hz (<= 5)")
    print("PASS" if ok else "FAIL")
    return 0 if ok else 1


def offboard(a):
    base, remote_base = a.bind_base, a.remote_base
    ok = True
    results = {}
    for clock in ("realtime", "lockstep"):
        extra = ["--lockstep"] if clock == "lockstep" else []
        proc = start_swarm(a.count, base, remote_base, extra)
        t0 = time.monotonic()
        out = subprocess.run(
            [str(BIN / "offboard"), "fly", "--connect", f"udpout:127.0.0.1:{base}", "--swarm", str(a.count),
             "--json", *extra, *(["--duration", str(a.duration)] if a.duration else [])],
            capture_output=True, text=True,
        )
        wall = time.monotonic() - t0
        stop(proc)
        if out.returncode != 0:
            print(f"{clock}: offboard exited {out.returncode}: {out.stderr[-2000:]}")
            return 1
        flights = json.loads(out.stdout)["flights"]
        results[clock] = flights
        landed = sum(f["landed"] for f in flights)
        rms = [f["pos_rms_m"] for f in flights]
        line = f"{clock}: {len(flights)} flights in {wall:.1f} s, {landed} landed, pos RMS {min(rms):.4f}..{max(rms):.4f} m"
        if clock == "realtime":
            p99 = max(f["jitter_p99_ms"] for f in flights)
            p50 = max(f["jitter_p50_ms"] for f in flights)
            line += f", control-period jitter worst p50 {p50:.3f} ms, worst p99 {p99:.3f} ms (target <= 2)"
            ok &= p99 <= 2.0
        ok &= landed == len(flights)
        print(line)
    # The lockstep flights against one single lockstep flight.
    proc = start_swarm(1, base, remote_base, ["--lockstep"])
    single = subprocess.run(
        [str(BIN / "offboard"), "fly", "--connect", f"udpout:127.0.0.1:{base}", "--json", "--lockstep",
         *(["--duration", str(a.duration)] if a.duration else [])],
        capture_output=True, text=True,
    )
    stop(proc)
    one = json.loads(single.stdout)
    keys = [k for k, v in one.items() if isinstance(v, float) and k not in ("wall_s",)]
    same = all(all(f[k] == one[k] for k in keys) for f in results["lockstep"])
    print(f"lockstep: every one of the {len(results['lockstep'])} flights has the single flight's figures "
          f"({', '.join(keys)}): {same}")
    ok &= same
    print("PASS" if ok else "FAIL")
    return 0 if ok else 1


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("what", choices=["vehicles", "offboard"])
    p.add_argument("--count", type=int, default=100)
    p.add_argument("--seconds", type=float, default=60.0, help="measured window (vehicles)")
    p.add_argument("--warmup", type=float, default=5.0)
    p.add_argument("--sample", type=int, default=10, help="vehicles listened to")
    p.add_argument("--fly", type=int, default=57, help="the vehicle MAVSDK flies")
    p.add_argument("--duration", type=float, default=None, help="trajectory time (offboard), s")
    p.add_argument("--bind-base", type=int, default=14580)
    p.add_argument("--remote-base", type=int, default=24540)
    a = p.parse_args()
    sys.exit(vehicles(a) if a.what == "vehicles" else offboard(a))


if __name__ == "__main__":
    main()
