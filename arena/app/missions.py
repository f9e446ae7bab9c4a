"""The missions service as one cleanup context: mission file, runner over the robot gateway."""

from __future__ import annotations

from collections.abc import AsyncIterator, Callable, Mapping
from typing import TYPE_CHECKING, cast

from aiohttp import web

from arena.app.keys import BUS, CONFIG, MISSION, MISSIONS, ROBOTS, SEATS, STORE
from arena.app.mission_state import MissionStateKeeper
from arena.app.services import Service
from arena.bus import POSES
from arena.missions.files import MissionPlan
from arena.missions.service import MissionService

if TYPE_CHECKING:
    from arena.model.types import RobotPose


def missions_context(
    plan: MissionPlan | None = None,
) -> Callable[[web.Application], AsyncIterator[None]]:
    """Cleanup context of the missions service, with `plan` (from `--mission FILE`) loaded."""

    async def missions_context(app: web.Application) -> AsyncIterator[None]:
        """Runner up after the robots; on shutdown it stops them before the gateway closes.
        With a store, the microcontroller agents' state survives a restart."""
        bus = app[BUS]
        keeper = MissionStateKeeper(app[MISSION], app[STORE]) if STORE in app else None
        service = app[MISSIONS] = MissionService(
            app[CONFIG],
            app[MISSION],
            app[ROBOTS].gateway,
            lambda: cast("Mapping[str, RobotPose]", bus.latest(POSES)),  # keyed by robot name
            app[SEATS],
        )
        if plan is not None:
            service.load(plan)
        if keeper is not None:  # after the plan: ready and go are restored for the same paths
            await keeper.start()
        try:
            yield
        finally:
            await service.close()
            if keeper is not None:
                await keeper.stop()

    return missions_context


def missions_service(plan: MissionPlan | None = None) -> Service:
    """The missions' context with `plan` loaded; the store (when there is one) keeps its state."""
    return Service(
        "missions",
        missions_context(plan),
        needs=(CONFIG, BUS, MISSION, SEATS, ROBOTS),
        provides=(MISSIONS,),
    )
