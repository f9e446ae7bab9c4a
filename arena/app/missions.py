"""The missions service as one cleanup context: mission file, runner over the robot gateway."""

from __future__ import annotations

from collections.abc import AsyncIterator, Callable, Mapping
from typing import TYPE_CHECKING, cast

from aiohttp import web

from arena.bus import POSES
from arena.keys import BUS, CONFIG, MISSION, MISSIONS, ROBOTS, SEATS
from arena.missions.files import MissionPlan
from arena.missions.service import MissionService

if TYPE_CHECKING:
    from arena.model.types import RobotPose


def missions_context(
    plan: MissionPlan | None = None,
) -> Callable[[web.Application], AsyncIterator[None]]:
    """Cleanup context of the missions service, with `plan` (from `--mission FILE`) loaded."""

    async def missions_context(app: web.Application) -> AsyncIterator[None]:
        """Runner up after the robots; on shutdown it stops them before the gateway closes."""
        bus = app[BUS]
        service = app[MISSIONS] = MissionService(
            app[CONFIG],
            app[MISSION],
            app[ROBOTS].gateway,
            lambda: cast("Mapping[str, RobotPose]", bus.latest(POSES)),  # keyed by robot name
            app[SEATS],
        )
        if plan is not None:
            service.load(plan)
        yield
        await service.close()

    return missions_context
