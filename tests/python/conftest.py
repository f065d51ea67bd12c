"""Fixtures for the real-client suite: each test starts its own `vehicle-sim` binary on its own
loopback ports and stops it; every wait has a timeout."""

import os
import random
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


def _ephemeral_low() -> int:
    try:
        return int(Path("/proc/sys/net/ipv4/ip_local_port_range").read_text().split()[0])
    except (OSError, ValueError, IndexError):
        return 32768


_HANDED_OUT = set()
_PORTS = random.Random(os.getpid())


def _port_range():
    """The ports this process hands out: 20,000 below the ephemeral range, split between
    pytest-xdist's workers (./test.sh runs two) so two tests side by side never draw the same."""
    low = _ephemeral_low()
    first = max(1024, low - 20000)
    worker = os.environ.get("PYTEST_XDIST_WORKER", "gw0")
    count = int(os.environ.get("PYTEST_XDIST_WORKER_COUNT", "1"))
    k = int(worker[2:]) if worker[2:].isdigit() else 0
    width = (low - first) // max(1, count)
    return first + k * width, first + (k + 1) * width


def free_udp_port() -> int:
    """A loopback UDP port nobody holds right now, taken below the kernel's ephemeral range so
    that no client's auto-bound socket (MAVProxy, MAVSDK, pymavlink) can be given it while a test
    still means to bind it (a bound-and-released ephemeral port raced that way once in CI)."""
    first, end = _port_range()
    for _ in range(2000):
        port = _PORTS.randrange(first, end)
        if port in _HANDED_OUT:
            continue
        s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            s.bind(("127.0.0.1", port))
        except OSError:
            continue
        finally:
            s.close()
        _HANDED_OUT.add(port)
        return port
    raise RuntimeError("no free loopback UDP port below the ephemeral range")


def _bindable(port: int) -> bool:
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        s.bind(("127.0.0.1", port))
        return True
    except OSError:
        return False
    finally:
        s.close()


def free_udp_run(n: int) -> int:
    """The first of `n` consecutive free loopback UDP ports below the ephemeral range, none
    handed out before (a swarm binds a run of ports)."""
    for _ in range(200):
        base = free_udp_port()
        ports = range(base, base + n)
        if base + n >= _port_range()[1] or any(p in _HANDED_OUT for p in ports[1:]):
            continue
        if all(_bindable(p) for p in ports[1:]):
            _HANDED_OUT.update(ports)
            return base
    raise RuntimeError("no run of free ports")


def stop_process(proc, timeout: float = 10.0) -> int:
    """Ctrl-C (SIGINT) to `proc`, as a user stops it; killed if it has not exited in `timeout` s.
    Its exit code."""
    if proc.poll() is None:
        proc.send_signal(signal.SIGINT)
        try:
            return proc.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            proc.kill()
    return proc.wait()


def read_view_url(proc, timeout: float = 10.0) -> str:
    """The URL `vehicle-sim --view` (or `vehicle-sim view`) prints on stdout."""
    import selectors

    sel = selectors.DefaultSelector()
    sel.register(proc.stdout, selectors.EVENT_READ)
    deadline = time.time() + timeout
    line = ""
    while time.time() < deadline:
        if not sel.select(timeout=max(0.0, deadline - time.time())):
            break
        line = proc.stdout.readline()
        if line.startswith("view: "):
            return line.split(" ", 1)[1].strip()
        if line == "":
            break
    raise AssertionError(f"no 'view: URL' line on stdout within {timeout} s (last: {line!r})")


def binary(name: str) -> Path:
    env = os.environ.get(name.upper().replace("-", "_") + "_BIN")
    if env:
        return Path(env)
    for profile in ("debug", "release"):
        p = ROOT / "target" / profile / name
        if p.exists():
            return p
    raise RuntimeError(f"{name} is not built: run `cargo build --workspace --bins` (./test.sh does)")


class Vehicle:
    """A running vehicle-sim: listens on `port`, streams to `client_port` (where MAVSDK or a
    udpin pymavlink listens)."""

    def __init__(self, tmp: Path, instance: int = 0, extra=()):
        self.port = free_udp_port()
        self.client_port = free_udp_port()
        self.instance = instance
        self.system_id = 1 + instance
        self.log_path = tmp / f"vehicle-sim-{instance}-{self.port}.log"
        self._log = open(self.log_path, "w")
        self.proc = subprocess.Popen(
            [
                str(binary("vehicle-sim")),
                "--instance", str(instance),
                "--bind", f"127.0.0.1:{self.port}",
                "--no-default-remotes",
                "--remote", f"127.0.0.1:{self.client_port}",
                # Each test its own data folder (PX4 SITL keeps its state the same way).
                "--data-dir", str(tmp / f"data-{self.port}"),
                *extra,
            ],
            stdout=subprocess.DEVNULL,
            stderr=self._log,
        )
        time.sleep(0.2)
        assert self.proc.poll() is None, self.log()

    def log(self) -> str:
        self._log.flush()
        return self.log_path.read_text()

    def stop(self):
        stop_process(self.proc, timeout=5)
        self._log.close()
        return self.proc.returncode


def run_mavproxy(vehicle, workdir, script, extra=()):
    """Runs MAVProxy headless against `vehicle`, typing `script` ((seconds to wait, command),
    ...) on its standard input; returns everything it printed."""
    tool = str(Path(sys.executable).with_name("mavproxy.py"))
    proc = subprocess.Popen(
        [tool, f"--master=udpout:127.0.0.1:{vehicle.port}", f"--state-basedir={workdir}", *extra],
        stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, cwd=workdir,
    )
    try:
        for wait, cmd in script:
            time.sleep(wait)
            proc.stdin.write(cmd + "\n")
            proc.stdin.flush()
        out, _ = proc.communicate(timeout=20)
    finally:
        if proc.poll() is None:
            proc.kill()
    return out


class ExternalVehicle:
    """A vehicle started by someone else (a PX4 SITL to compare with): only the port it streams
    to, where the client listens. Set VEHICLE_CLIENT_PORT=14540 to run a test against one."""

    def __init__(self, client_port: int):
        self.client_port = client_port
        self.port = None
        self.system_id = 1


@pytest.fixture
def vehicle(tmp_path):
    external = os.environ.get("VEHICLE_CLIENT_PORT")
    if external:
        yield ExternalVehicle(int(external))
        return
    v = Vehicle(tmp_path)
    yield v
    code = v.stop()
    assert code == 0, f"vehicle-sim exited {code}:\n{v.log()[-3000:]}"


@pytest.fixture
def make_vehicle(tmp_path):
    made = []

    def make(**kw):
        v = Vehicle(tmp_path, **kw)
        made.append(v)
        return v

    yield make
    for v in made:
        v.stop()
