"""The simulated side of `arena demo`: live cameras, robots and the config that names them.

The overhead camera is rendered live from the robots' true poses; each robot has its own
first-person camera; both are served like the IP Webcam app and rendered in processes of their own
(arena.sim.demo.cameras), as phones would, so that rendering never waits for the server's
interpreter lock. The robots speak the real TCP protocol. `arena.cli.demo_run` puts the real server between them.
"""

from __future__ import annotations

import asyncio
import contextlib
import dataclasses
import logging
import secrets
from collections.abc import AsyncIterator, Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from arena.config import ArenaConfig, OperatorConfig, load_config
from arena.model.types import Pose2D
from arena.sim.demo.arena import (
    MAX_ROBOTS,
    DemoCamera,
    DemoRobot,
    demo_bounds,
    demo_robots,
    overhead_specs,
    write_demo_config,
)
from arena.sim.demo.cameras import FpvProcess, OverheadProcess
from arena.sim.fpv.world import DEFAULT_LATENCY_S, world_from_config
from arena.sim.ipwebcam.relayed import RelayedCamera
from arena.sim.ipwebcam.server import IpWebcamSim
from arena.sim.overhead.live import LiveRobot, sim_robot_state
from arena.sim.ports import free_port_block
from arena_robot_clients.sim import DriveModel, SimRobot

_LOGGER = logging.getLogger(__name__)

OVERHEAD_FPS = 30.0
FPV_FPS = 15.0


def walls(cameras: int) -> tuple[float, float, float, float]:
    """The arena's walls, 5 cm outside the game's bounds (robot centres), all in the overhead
    cameras' views."""
    x0, y0, x1, y1 = demo_bounds(cameras)
    return (x0 - 0.05, y0 - 0.05, x1 + 0.05, y1 + 0.05)


@dataclass(frozen=True)
class DemoOptions:
    """What `arena demo` was asked for."""

    robots: int = 2
    cameras: int = 1  # overhead cameras: 1, or 2 side by side over a wider arena
    bots: int = 0
    headless: bool = False
    duration_s: float | None = None
    port: int = 8080
    data_dir: Path = Path(".arena")
    database_url: str | None = None
    # More `[game]` lines for arena.toml, checked as the file is (scripts/screenshots.py: a
    # longer game, `lives = 5`).
    game_lines: tuple[str, ...] = ()
    # The robots' cameras: how late their frames are published after capture (each robot's
    # `camera_latency_s`), and whether they stamp them (X-Timestamp) or, as the app, do not.
    fpv_latency_s: float = DEFAULT_LATENCY_S
    fpv_stamps: bool = True
    # `[hub] silent_client_s`: how long a silent browser stays connected (None: the default). A
    # machine that starves its browsers (a test run on a loaded one) keeps them with a longer cut.
    silent_client_s: float | None = None


@dataclass
class Demo:
    """The running parts, for the CLI's printout, tests and benchmarks."""

    config: ArenaConfig
    robots: list[SimRobot]
    overheads: dict[str, IpWebcamSim]  # the overhead cameras by name, in config order
    cameras: dict[str, IpWebcamSim]  # each robot's own camera, as rendered
    phones: dict[str, RelayedCamera]  # and as its phone sends it (the robots' camera URLs)
    renderers: dict[str, OverheadProcess]  # each overhead camera's renderer
    password: str

    @property
    def overhead(self) -> IpWebcamSim:
        """The (first) overhead camera."""
        return next(iter(self.overheads.values()))

    @property
    def renderer(self) -> OverheadProcess:
        """The (first) overhead camera's renderer."""
        return next(iter(self.renderers.values()))

    @property
    def base_url(self) -> str:
        """The server's address."""
        return f"http://127.0.0.1:{self.config.server.port}"

    def truth(self) -> dict[str, tuple[float, Pose2D]]:
        """Every robot's true pose now, with the time of its physics tick."""
        return {r.name: (r.pose_at[0], r.pose_at[1]) for r in self.robots}

    def urls(self) -> dict[str, str]:
        """What a person opens."""
        base = self.base_url
        return {
            "home": f"{base}/",
            "kiosk": f"{base}/highscores",
            "operator": f"{base}/operator",
            **{
                f"camera {name}"
                if len(self.overheads) > 1
                else "overhead camera": f"{sim.url}/video"
                for name, sim in self.overheads.items()
            },
        }


def _sim_robot(robot: DemoRobot, config: ArenaConfig, seed: int, cameras: int) -> SimRobot:
    """A simulated robot for a configured one, at its start pose."""
    rc = config.robot(robot.name)
    assert rc is not None
    model = DriveModel(
        wheel_radius_m=rc.wheel_radius_m,
        wheel_distance_m=rc.wheel_distance_m,
        max_wheel_speed_rad_s=rc.max_wheel_speed_rad_s,
    )
    return SimRobot(
        robot.name,
        "127.0.0.1",
        config.gateway.main_port,
        token=robot.token,
        model=model,
        start_pose=robot.start,
        seed=seed,
        walls=walls(cameras),
    )


@contextlib.asynccontextmanager
async def running_sim(options: DemoOptions) -> AsyncIterator[Demo]:
    """The cameras serving and the config written for them; stopped on leaving.

    The robots are made but not started: `robots_running` starts them once a server listens.
    """
    async with contextlib.AsyncExitStack() as stack:
        # Cameras first: their addresses go into the config. Producers are bound once the
        # robots exist; a camera renders only while someone watches.
        robots: list[SimRobot] = []
        renderers: dict[str, Any] = {}  # "overhead", "fpv": the render processes, once started
        specs = overhead_specs(options.cameras)
        overheads: dict[str, IpWebcamSim] = {}
        for name, spec in specs:
            # A frame exists once its exposure has ended: published no sooner than half an
            # exposure after its capture time (mid-exposure), later when the render takes longer.
            overhead = IpWebcamSim.live(
                _overhead_producer(renderers, name),
                fps=OVERHEAD_FPS,
                latency_s=spec.exposure_s / 2,
            )
            await overhead.start()
            stack.push_async_callback(overhead.stop)
            overheads[name] = overhead
        cameras: dict[str, IpWebcamSim] = {}
        phones: dict[str, RelayedCamera] = {}
        for i in range(options.robots):
            name = f"robot{i + 1}"
            # Rendered here and stamped; sent `fpv_latency_s` after capture by a process of its
            # own, as a phone sends them whatever the server's loop is doing.
            cam = IpWebcamSim.live(_fpv_producer(renderers, name), fps=FPV_FPS)
            await cam.start()
            stack.push_async_callback(cam.stop)
            cameras[name] = cam
            phone = RelayedCamera(cam.url, options.fpv_latency_s, stamps=options.fpv_stamps)
            await phone.start()
            stack.push_async_callback(phone.stop)
            phones[name] = phone
        plan = demo_robots(options.robots, [p.url for p in phones.values()])

        folder = options.data_dir / "demo"
        folder.mkdir(parents=True, exist_ok=True)
        demo_cameras = []
        for name, spec in specs:
            calibration = folder / ("overhead.yaml" if len(specs) == 1 else f"overhead-{name}.yaml")
            spec.camera_model().save(calibration)
            demo_cameras.append(DemoCamera(name, overheads[name].url, calibration))
        gateway_port = free_port_block(MAX_ROBOTS + 1)
        path = write_demo_config(
            folder,
            plan,
            demo_cameras,
            gateway_port,
            quick_games=options.headless,
            game_lines=options.game_lines,
            camera_latency_s=options.fpv_latency_s,
            silent_client_s=options.silent_client_s,
        )
        config = load_config(path)
        password = secrets.token_urlsafe(12)
        config = dataclasses.replace(
            config,
            operator=OperatorConfig(password=password),
            server=dataclasses.replace(
                config.server, port=options.port, data_dir=options.data_dir.resolve()
            ),
        )
        robots.extend(_sim_robot(r, config, i, options.cameras) for i, r in enumerate(plan))
        live = []
        for robot, planned in zip(robots, plan, strict=True):
            rc = config.robot(robot.name)
            assert rc is not None
            live.append(
                LiveRobot(
                    robot.name,
                    planned.marker_id,
                    sim_robot_state(robot),
                    marker_size_m=rc.marker_size_m,
                    marker_height_m=rc.marker_height_m,
                )
            )
        overhead_renderers = {name: OverheadProcess(spec, live) for name, spec in specs}
        fpv = FpvProcess([r.name for r in robots], _poses_reader(live), world_from_config(config))
        children: list[OverheadProcess | FpvProcess] = [*overhead_renderers.values(), fpv]

        async def stop_rendering() -> None:
            """The phones, the cameras' captures (a frame in flight is finished), the children."""
            for phone in phones.values():
                await phone.stop()
            for camera in (*overheads.values(), *cameras.values()):
                await camera.stop()
            await asyncio.gather(*(asyncio.to_thread(child.close) for child in children))

        stack.push_async_callback(stop_rendering)
        await asyncio.gather(*(asyncio.to_thread(child.start) for child in children))
        renderers.update({f"overhead {name}": r for name, r in overhead_renderers.items()}, fpv=fpv)
        yield Demo(config, robots, overheads, cameras, phones, overhead_renderers, password)


@contextlib.asynccontextmanager
async def robots_running(robots: list[SimRobot]) -> AsyncIterator[None]:
    """The simulated robots connected (and reconnecting) until leaving."""
    for robot in robots:
        robot.start()
    try:
        yield
    finally:
        await asyncio.gather(*(robot.close() for robot in robots))


def _overhead_producer(renderers: Mapping[str, Any], name: str) -> Callable[[float], bytes]:
    """Overhead camera `name`'s producer: its frame at capture time t from its render process."""
    return lambda t: renderers[f"overhead {name}"].jpeg(t)


def _fpv_producer(renderers: Mapping[str, Any], name: str) -> Callable[[float], bytes]:
    """Robot `name`'s camera's producer: a frame at capture time t from the FPV process."""
    return lambda t: renderers["fpv"].jpeg(name, t)


def _poses_reader(robots: list[LiveRobot]) -> Callable[[float], Mapping[str, Pose2D]]:
    """What the first-person cameras read: every robot's true pose at capture time t by name,
    carried from its latest physics tick along its arc as the overhead camera's are."""

    def poses(t: float) -> Mapping[str, Pose2D]:
        return {r.name: r.pose(t) for r in robots}

    return poses
