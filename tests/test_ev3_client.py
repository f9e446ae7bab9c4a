"""The EV3 client: Python 3.5 syntax, settings, motor backends, and a real gateway on loopback."""

from __future__ import annotations

import ast
import asyncio
import itertools
import json
import math
import sys
import threading
import types
from pathlib import Path

import pytest

from arena.robots.gateway import RobotGateway
from arena_robot_clients.ev3.client import Ev3Client
from arena_robot_clients.ev3.motors import (
    Ev3dev2Pen,
    Ev3dev2Wheels,
    FakePen,
    FakeWheels,
    PybricksPen,
    PybricksWheels,
    open_pen,
    open_wheels,
)
from arena_robot_clients.ev3.settings import Settings, SettingsError, load_settings
from tests.polling import eventually
from tests.robots_kit import ClientThread, make_config

ROOT = Path(__file__).resolve().parent.parent
OLD_PYTHON_FILES = sorted(
    [
        *(ROOT / "robot_clients" / "ev3").glob("*.py"),
        *(ROOT / "robot_clients" / "micro").glob("*.py"),
    ]
)
# What the robots have: the standard library of Python 3.5 (and MicroPython's u-modules).
ALLOWED_IMPORTS = {
    "argparse",
    "configparser",
    "json",
    "math",
    "os",
    "uos",
    "random",
    "select",
    "socket",
    "sys",
    "time",
    "usocket",
    "uselect",
    "ujson",
    "pybricks",
    "ev3dev2",
    "arena_micro",
}


@pytest.mark.parametrize("path", OLD_PYTHON_FILES, ids=lambda p: f"{p.parent.name}/{p.name}")
def test_robot_side_code_is_python_3_5(path):
    tree = ast.parse(path.read_text(encoding="utf-8"), feature_version=(3, 5))
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            names = [node.module or ""] if node.level == 0 else []
        else:
            assert not isinstance(node, ast.JoinedStr | ast.AnnAssign | ast.AsyncFunctionDef)
            continue
        for name in names:
            assert name.split(".")[0] in ALLOWED_IMPORTS, f"{path.name} imports {name}"


def test_old_python_files_were_found():
    assert {p.name for p in OLD_PYTHON_FILES} >= {"client.py", "motors.py", "arena_micro.py"}


def test_settings_from_ini_and_command_line(tmp_path):
    ini = tmp_path / "robot.ini"
    ini.write_text(
        "[arena]\nserver = 10.0.0.2\nrobot = ide1202\ntoken = k\n"
        "[motors]\nleft = A\nright = D\n[client]\nodometry_hz = 15\n"
    )
    settings = load_settings(["--config", str(ini), "--robot", "other", "--port", "19000"])
    assert (settings.server, settings.robot, settings.main_port) == ("10.0.0.2", "other", 19000)
    assert (settings.left_port, settings.right_port, settings.token) == ("A", "D", "k")
    assert settings.odometry_hz == 15.0
    ini.write_text("[arena]\nserver = x\nrobot = r\nspeed = 3\n")
    with pytest.raises(SettingsError, match=r"\[arena\] speed is not a known setting"):
        load_settings(["--config", str(ini)])
    with pytest.raises(SettingsError, match="odometry_hz"):
        load_settings(["--server", "h", "--robot", "r", "--odometry-hz", "50"])
    with pytest.raises(SettingsError, match="share port"):
        Settings("h", "r", left_port="B", right_port="B")
    with pytest.raises(SettingsError):
        load_settings(["--robot", "r"])  # no server


def _fake_module(name: str, **attrs) -> types.ModuleType:
    module = types.ModuleType(name)
    module.__dict__.update(attrs)
    return module


class _PybricksMotor:
    def __init__(self, port):
        self.port, self.running, self.stopped = port, None, False

    def run(self, deg_s):
        self.running = deg_s

    def speed(self):
        return 180.0

    def stop(self):
        self.stopped = True


class _Ev3devMotor:
    count_per_rot, max_speed, speed = 360, 1050, 720

    def __init__(self, port):
        self.port, self.sp, self.stop_action = port, None, None

    def run_forever(self, speed_sp):
        self.sp = speed_sp

    def stop(self, stop_action):
        self.stop_action = stop_action


def test_motor_backends_convert_units(monkeypatch):
    port = types.SimpleNamespace(A="pA", B="pB", C="pC", D="pD")
    monkeypatch.setitem(sys.modules, "pybricks", _fake_module("pybricks"))
    monkeypatch.setitem(
        sys.modules,
        "pybricks.ev3devices",
        _fake_module("pybricks.ev3devices", Motor=_PybricksMotor),
    )
    monkeypatch.setitem(
        sys.modules, "pybricks.parameters", _fake_module("pybricks.parameters", Port=port)
    )
    wheels = open_wheels("auto", "B", "C")
    assert isinstance(wheels, PybricksWheels) and wheels.left.port == "pB"
    wheels.set_speeds(math.pi, -math.pi / 2)
    assert (wheels.left.running, wheels.right.running) == pytest.approx((180.0, -90.0))
    assert wheels.speeds() == pytest.approx((math.pi, math.pi))
    motor = _fake_module("ev3dev2.motor", LargeMotor=_Ev3devMotor, OUTPUT_B="outB", OUTPUT_C="outC")
    monkeypatch.setitem(sys.modules, "ev3dev2", _fake_module("ev3dev2", motor=motor))
    monkeypatch.setitem(sys.modules, "ev3dev2.motor", motor)
    wheels = open_wheels("ev3dev2", "B", "C")
    assert isinstance(wheels, Ev3dev2Wheels) and wheels.right.port == "outC"
    wheels.set_speeds(2 * math.pi, 100.0)
    assert (wheels.left.sp, wheels.right.sp) == (360, 1050)  # clamped to the motor's max
    assert wheels.speeds() == pytest.approx((4 * math.pi, 4 * math.pi))
    wheels.stop()
    assert wheels.left.stop_action == "coast"


class _PybricksPenMotor:
    def __init__(self, port):
        self.port = port
        self.targets = []

    def reset_angle(self, angle):
        self.angle = angle

    def run_target(self, speed, target, wait=True):
        self.targets.append((speed, target, wait))


class _Ev3devPenMotor:
    count_per_rot = 360

    def __init__(self, port):
        self.port = port
        self.runs = []

    def run_to_abs_pos(self, **kwargs):
        self.runs.append(kwargs)


def test_pen_motor_backends_and_settings(monkeypatch):
    assert open_pen("fake", None, 90.0) is None  # no pen configured
    port = types.SimpleNamespace(A="pA", B="pB", C="pC", D="pD")
    monkeypatch.setitem(sys.modules, "pybricks", _fake_module("pybricks"))
    monkeypatch.setitem(
        sys.modules,
        "pybricks.ev3devices",
        _fake_module("pybricks.ev3devices", Motor=_PybricksPenMotor),
    )
    monkeypatch.setitem(
        sys.modules, "pybricks.parameters", _fake_module("pybricks.parameters", Port=port)
    )
    pen = open_pen("auto", "A", 75.0)
    assert isinstance(pen, PybricksPen) and pen.motor.port == "pA" and pen.motor.angle == 0
    pen.set(True)
    pen.set(False)
    assert pen.motor.targets == [(360, 75.0, False), (360, 0, False)]
    motor = _fake_module("ev3dev2.motor", MediumMotor=_Ev3devPenMotor, OUTPUT_A="outA")
    monkeypatch.setitem(sys.modules, "ev3dev2", _fake_module("ev3dev2", motor=motor))
    monkeypatch.setitem(sys.modules, "ev3dev2.motor", motor)
    pen = open_pen("ev3dev2", "A", -90.0)
    assert isinstance(pen, Ev3dev2Pen)
    pen.set(True)
    assert pen.motor.runs == [{"position_sp": -90, "speed_sp": 360, "stop_action": "hold"}]
    for kwargs, reason in [
        ({"pen_port": "E"}, "pen: motor port 'E'"),
        ({"pen_port": "B"}, "cannot share port B"),
        ({"pen_port": "A", "pen_down_deg": 0}, "pen_down_deg"),
    ]:
        with pytest.raises(SettingsError, match=reason):
            Settings("host", "r", **kwargs)
    assert Settings("host", "r", pen_port="A").pen_down_deg == 90.0


class _Robot(ClientThread):
    """An Ev3Client with fake wheels running in its own thread (it is blocking code)."""

    def __init__(self, config, name: str):
        settings = Settings(
            "127.0.0.1",
            name,
            main_port=config.gateway.main_port,
            backend="fake",
            odometry_hz=20.0,
            backoff_max_s=0.4,
        )
        self.wheels = FakeWheels()
        self.pen = FakePen("A", 90.0)
        super().__init__(Ev3Client(settings, self.wheels, pen=self.pen))


async def test_ev3_client_against_the_real_gateway():
    config = make_config(["ev3a"], pool_size=2)
    odometry = []
    gateway = RobotGateway(config, odometry.append, lambda state: None)
    await gateway.start()
    try:
        with _Robot(config, "ev3a") as robot:
            await eventually(lambda: gateway.links["ev3a"].connected, timeout_s=20)
            assert gateway.drive("ev3a", 3.0, 30.0, ttl_s=0.3)  # gateway clamps to 20
            await eventually(lambda: robot.wheels.commanded == (3.0, 15.0))  # robot clamps to 15
            await eventually(lambda: any(s.omega_right == 15.0 for s in odometry))
            await eventually(lambda: robot.wheels.commanded == (0.0, 0.0), timeout_s=20)  # ttl
            start = len(odometry)
            await eventually(lambda: len(odometry) >= start + 10, timeout_s=20)
            rate = 10 / (odometry[start + 9].t - odometry[start].t)
            assert 12.0 <= rate <= 30.0
            await eventually(lambda: gateway.links["ev3a"].rtt_ms is not None)
            gateway.pen("ev3a", True)
            await eventually(lambda: robot.client.pen_down)
            assert robot.pen.history == [True]  # the pen motor turned down
            # The link dies (server side): the client lifts its pen, reconnects with backoff and
            # gets its pen state again.
            assert gateway.disconnect("ev3a", "test drops it")
            await eventually(lambda: robot.client.connects == 2, timeout_s=20)
            await eventually(lambda: robot.client.pen_down)
            assert robot.pen.history == [True, False, True]
            gateway.drive("ev3a", 1.0, 1.0, ttl_s=2.0)
            await eventually(lambda: robot.wheels.commanded == (1.0, 1.0))
            stops_before = robot.wheels.stops
            await gateway.stop()  # shutdown: the robot is told to stop
            await eventually(lambda: robot.wheels.stops > stops_before, timeout_s=20)
            assert robot.wheels.commanded == (0.0, 0.0)
    finally:
        await gateway.stop()


@pytest.mark.slow
async def test_ev3_client_stops_and_reconnects_when_the_server_goes_silent():
    """A server that welcomes, sends one long drive and then says nothing (half-open WiFi)."""
    hellos = []
    done = asyncio.Event()

    async def main_port(reader, writer):
        hellos.append(json.loads(await reader.readline()))
        writer.write(json.dumps({"type": "assign", "port": pool_port, "session": "s"}).encode()
                     + b"\n")  # fmt: skip
        await writer.drain()
        writer.close()

    async def pool(reader, writer):
        await reader.readline()
        writer.write(b'{"type": "welcome", "heartbeat_s": 0.1}\nnot json at all\n')
        writer.write(b'{"type": "drive", "left": 2, "right": 2, "ttl_s": 2.0, "seq": 1}\n')
        await writer.drain()
        await done.wait()  # silent from now on
        writer.close()

    main_server = await asyncio.start_server(main_port, "127.0.0.1", 0)
    pool_server = await asyncio.start_server(pool, "127.0.0.1", 0)
    pool_port = pool_server.sockets[0].getsockname()[1]
    settings = Settings("127.0.0.1", "ev3s", main_port=main_server.sockets[0].getsockname()[1],
                        backend="fake", backoff_max_s=0.4)  # fmt: skip
    wheels = FakeWheels()
    client = Ev3Client(settings, wheels)
    thread = threading.Thread(target=client.run, daemon=True)
    thread.start()
    try:
        await eventually(lambda: wheels.commanded == (2.0, 2.0), timeout_s=20)
        started = asyncio.get_running_loop().time()
        await eventually(lambda: wheels.commanded == (0.0, 0.0), timeout_s=20)
        # Stopped by the silence watchdog (1 s), well before the 2 s ttl ran out.
        assert asyncio.get_running_loop().time() - started < 1.6
        assert "silent" in (client.last_error or "")
        await eventually(lambda: len(hellos) >= 2, timeout_s=20)  # and it dials again
        assert hellos[0] == {"type": "hello", "robot": "ev3s", "protocol": 1}
    finally:
        client.shutdown()
        thread.join(timeout=3.0)
        done.set()
        await asyncio.sleep(0)
        main_server.close()
        pool_server.close()


async def test_ev3_client_backs_off_exponentially_while_refused():
    """A main port that refuses every hello: the client retries, waiting longer each time."""
    loop = asyncio.get_running_loop()
    hellos: list[float] = []

    async def main_port(reader, writer):
        await reader.readline()
        hellos.append(loop.time())
        writer.write(b'{"type": "error", "reason": "unknown robot \'ev3b\'"}\n')
        await writer.drain()
        writer.close()

    server = await asyncio.start_server(main_port, "127.0.0.1", 0)
    settings = Settings("127.0.0.1", "ev3b", main_port=server.sockets[0].getsockname()[1],
                        backend="fake", backoff_max_s=0.8)  # fmt: skip
    client = Ev3Client(settings, FakeWheels())
    thread = threading.Thread(target=client.run, daemon=True)
    thread.start()
    try:
        await eventually(lambda: len(hellos) >= 5, timeout_s=20)
    finally:
        client.shutdown()
        thread.join(timeout=3.0)
        server.close()
    assert not thread.is_alive()
    assert "unknown robot" in client.last_error and client.connects == 0
    gaps = [b - a for a, b in itertools.pairwise(hellos[:5])]
    # Waits of 0.2, 0.4, 0.8, 0.8 s (backoff_max_s), each with +-50 % jitter.
    assert gaps[0] >= 0.09, gaps
    assert gaps[2] >= 0.38 and gaps[3] >= 0.38, gaps  # it grew: not a fixed retry period
    assert max(gaps) <= 1.35, gaps  # and stopped growing at backoff_max_s
