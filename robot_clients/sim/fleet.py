"""Run many simulated robots in one asyncio process."""

from __future__ import annotations

import asyncio
from collections.abc import Sequence
from typing import Any

from arena.model.types import Pose2D

from .physics import DriveModel
from .robot import SimRobot


def make_fleet(
    names: Sequence[str],
    server_host: str,
    main_port: int,
    *,
    models: Sequence[DriveModel] | None = None,
    tokens: Sequence[str | None] | None = None,
    **options: Any,
) -> list[SimRobot]:
    """One SimRobot per name, started on a line 0.3 m apart so they do not overlap."""
    robots = []
    for index, name in enumerate(names):
        robots.append(
            SimRobot(
                name,
                server_host,
                main_port,
                token=tokens[index] if tokens else None,
                model=models[index] if models else None,
                start_pose=Pose2D(0.3 * (index + 1), 0.3, 0.0),
                seed=index,
                **options,
            )
        )
    return robots


async def run_fleet(robots: Sequence[SimRobot], duration_s: float | None = None) -> None:
    """Run `robots` until `duration_s` has passed (or forever), then close them all."""
    for robot in robots:
        robot.start()
    try:
        if duration_s is None:
            await asyncio.Event().wait()
        else:
            await asyncio.sleep(duration_s)
    finally:
        await asyncio.gather(*(robot.close() for robot in robots))
