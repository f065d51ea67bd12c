#!/usr/bin/env python3
"""The faster-than-real-time figures of the README, measured as users run the binaries.

    .venv/bin/python tools/speed_check.py mission     # examples/mavsdk_mission.py at --speed N
    .venv/bin/python tools/speed_check.py lockstep    # one offboard flying K vehicles in lockstep

`mission`: examples/mavsdk_mission.py (upload, fly four waypoints, RTL, land; unmodified,
MAVSDK's own timeouts) against a fresh `vehicle-sim --speed N` each run, 10 runs at each N of a
ladder until one fails; its wall time, client start-up included, against N = 1. Prints the
highest N that passed 10 of 10.

`lockstep`: `vehicle-sim --count K --lockstep` and `offboard fly --lockstep --swarm K` (each its
own rectangle: climb, 60 s, land) for K = 1, 10, 100: simulated vehicle-seconds per wall second.

Needs `cargo build --release -p vehicle-sim -p offboard` and the test venv (./test.sh makes it).
"""

import argparse
import json
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
BIN = ROOT / "target" / "release"
sys.path.insert(0, str(ROOT / "tests" / "python"))

from conftest import free_udp_port as free_port, free_udp_run as free_run  # noqa: E402


def mission_once(speed):
    port, client = free_port(), free_port()
    v = subprocess.Popen([str(BIN / "vehicle-sim"), "--bind", f"127.0.0.1:{port}", "--no-default-remotes",
                          "--remote", f"127.0.0.1:{client}", "--data-dir", "none", "--speed", str(speed)],
                         stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        time.sleep(0.2)
        t0 = time.monotonic()
        out = subprocess.run([sys.executable, str(ROOT / "examples" / "mavsdk_mission.py"), "--listen",
                              f"udpin://127.0.0.1:{client}"], capture_output=True, text=True, timeout=180)
        wall = time.monotonic() - t0
        ok = out.returncode == 0 and "landed and disarmed" in out.stdout
        why = "" if ok else (out.stdout + out.stderr).strip().splitlines()[-1:]
        return ok, wall, why
    except subprocess.TimeoutExpired:
        return False, 180.0, ["timed out"]
    finally:
        v.kill()
        v.wait()


def mission(args):
    ok, base, why = mission_once(1)
    assert ok, why
    print(f"--speed 1: {base:.1f} s")
    best = None
    for n in args.ladder:
        runs = [mission_once(n) for _ in range(args.runs)]
        passed = sum(r[0] for r in runs)
        walls = sorted(r[1] for r in runs if r[0])
        median = walls[len(walls) // 2] if walls else float("nan")
        fails = [r[2] for r in runs if not r[0]]
        print(f"--speed {n}: {passed}/{args.runs} passed, median {median:.1f} s ({base / median:.1f}x faster){'; failures: ' + str(fails[:3]) if fails else ''}")
        if passed < args.runs:
            break
        best = (n, median)
    if best:
        print(f"highest N passing {args.runs}/{args.runs}: {best[0]} ({best[1]:.1f} s against {base:.1f} s at N = 1)")


def lockstep(args):
    for k in args.counts:
        base = free_run(k)
        v = subprocess.Popen([str(BIN / "vehicle-sim"), "--count", str(k), "--bind", f"127.0.0.1:{base}",
                              "--no-default-remotes", "--lockstep", "--data-dir", "none"],
                             stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        try:
            time.sleep(0.5 + k * 0.01)
            t0 = time.monotonic()
            out = subprocess.run([str(BIN / "offboard"), "fly", "--lockstep", "--json", "--connect",
                                  f"udpout:127.0.0.1:{base}", "--swarm", str(k)],
                                 capture_output=True, text=True, timeout=900)
            wall = time.monotonic() - t0
            assert out.returncode == 0, out.stderr[-2000:]
            j = json.loads(out.stdout)
            flights = j.get("flights", [j])
            landed = sum(f["landed"] for f in flights)
            # Each flight: climb 8 s, the 60 s rectangle, and its landing (about 5 s).
            sim = 73.0 * len(flights)
            print(f"lockstep K={k}: {landed}/{len(flights)} landed in {wall:.2f} s of wall time: "
                  f"{sim / wall:.0f} vehicle-seconds a wall second")
        finally:
            v.kill()
            v.wait()


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = p.add_subparsers(dest="what", required=True)
    m = sub.add_parser("mission")
    m.add_argument("--ladder", type=float, nargs="+", default=[10, 20, 50, 100])
    m.add_argument("--runs", type=int, default=10)
    m.set_defaults(run=mission)
    ls = sub.add_parser("lockstep")
    ls.add_argument("--counts", type=int, nargs="+", default=[1, 10, 100])
    ls.set_defaults(run=lockstep)
    args = p.parse_args()
    args.run(args)


if __name__ == "__main__":
    main()
