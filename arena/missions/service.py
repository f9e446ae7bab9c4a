"""The missions service: the loaded mission file, the runner that drives it (or a drawing), and the
records of finished runs."""

from __future__ import annotations

import asyncio
import logging
import time
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

from arena.access.seats import Seats
from arena.config import ArenaConfig
from arena.missions.files import Area, MissionPlan, agent_references, file_limits
from arena.missions.parsing import parse_mission
from arena.missions.program import Program, Record, drawing_program, mission_program
from arena.missions.records import save_record
from arena.missions.runner import MissionRunner, Robots, RunError, RunState
from arena.model.drawing import Paper, Stroke, clip
from arena.model.mission import Mission
from arena.model.numbers import NumberError, finite_number
from arena.model.types import RobotPose

_LOGGER = logging.getLogger(__name__)

MAX_STROKES = 200
MAX_STROKE_POINTS = 2000


class MissionService:
    """Loads missions, starts runs (mission or drawing) and keeps their records."""

    def __init__(
        self,
        config: ArenaConfig,
        mission: Mission,
        robots: Robots,
        poses: Callable[[], Mapping[str, RobotPose]],
        seats: Seats,
    ) -> None:
        """The service for `config`; `mission` is the microcontroller API's state; `seats` says
        which robots game players hold (a run's robots are reserved there while it goes)."""
        self.config = config
        self.mission = mission
        self.seats = seats
        self.agents = agent_references((r.name, r.agent_id) for r in config.robots)
        self._robot_of = {r.agent_id: r.name for r in config.robots}
        area = config.missions.area_m
        self.area = Area(*area) if area is not None else None
        paper = config.missions.paper_m or area
        self.paper = Paper(*paper) if paper is not None else None
        self.plan: MissionPlan | None = None
        self.file_limits = file_limits(config.missions)
        self._parsing = asyncio.Lock()
        self.runs_dir = config.server.data_dir / "runs"
        self.last: dict[str, Any] | None = None  # the last finished run: record, files
        self._saving: set[asyncio.Task[None]] = set()
        self.runner = MissionRunner(
            config, robots, poses, start_gate=self._start_gate, on_finish=self._finished
        )

    def _start_gate(self, at_start: frozenset[int]) -> bool:
        """Robots driven here are ready once at their start; go when every agent is ready (the
        microcontroller agents say so on `PUT /agentReady`)."""
        for agent in at_start:
            self.mission.set_ready(agent, True)
        return self.mission.go

    def load(self, plan: MissionPlan) -> None:
        """Make `plan` the mission: its paths go to the microcontroller API (others cleared)."""
        self._check_no_run()
        for agent in self.mission.agent_ids:
            waypoints = plan.paths.get(agent, ())
            times = [w.t for w in waypoints]
            self.mission.set_path(
                agent,
                [(w.x, w.y) for w in waypoints],
                None if None in times else [t for t in times if t is not None],
            )
        self.mission.reset()
        self.plan = plan

    def _check_no_run(self) -> None:
        """Refuse a new mission while a run goes on."""
        if self.runner.state in (RunState.RUNNING, RunState.PAUSED):
            raise RunError(f"a run is {self.runner.state.value}: abort it first")

    async def load_upload(self, name: str, data: bytes) -> MissionPlan:
        """Parse and validate an uploaded mission file in a worker process (one at a time), then
        load it (MissionFileError if bad; RunError while a run goes on, before and after)."""
        self._check_no_run()
        async with self._parsing:
            plan = await parse_mission(name, data, self.agents, self.area, self.file_limits)
        self.load(plan)
        return plan

    def start_mission(self) -> Program:
        """Run the loaded mission with the connected robots the camera sees."""
        if self.plan is None:
            raise RunError("no mission loaded")
        program = mission_program(self.plan, self._robot_of, self.runner.connected())
        self._start(program)
        return program

    def start_drawing(
        self, strokes: Sequence[Sequence[tuple[float, float]]], robots: Sequence[str] | None
    ) -> tuple[Program, int]:
        """Clip `strokes` to the paper and draw them with the given (or every seen) robots;
        returns the program and how many points were beyond the paper."""
        if self.paper is None:
            raise RunError("no paper: set missions.paper_m (or missions.area_m) in the config")
        kept, outside = clip(strokes, self.paper)
        if not kept:
            raise RunError("no stroke is on the paper")
        here = self.runner.connected()
        if not here:
            raise RunError("no robot is connected and seen by the camera")
        if robots is not None:
            unknown = [r for r in robots if r not in here]
            if unknown:
                raise RunError(f"not connected or not seen: {', '.join(unknown)}")
            here = {r: here[r] for r in robots}
        else:  # every robot seen that no game player holds
            here = {r: p for r, p in here.items() if self.seats.of_robot(r) is None}
            if not here:
                raise RunError("every robot seen is held by a game player")
        program = drawing_program(kept, here)
        self._start(program)
        return program, outside

    def quit_drawing(self, robot: str) -> None:
        """The person at `robot` quits its drawing: the robot stops now and its drawing, if one
        runs, is aborted. Refused for a run of this robot's that is not a drawing by it alone."""
        active = self.runner.active_robots()
        if active is not None and robot in active:
            program = self.runner.program
            if program is None or program.kind != "drawing" or active != {robot}:
                others = ", ".join(sorted(active - {robot})) or "none"
                raise PermissionError(
                    f"the run is not {robot}'s own drawing (its other robots: {others}): "
                    "only the operator can stop it"
                )
            self.runner.abort(f"quit at {robot}")
        self.runner.stop_robot(robot)

    def _start(self, program: Program) -> None:
        """Run `program` unless a game player holds one of its robots; until it ends its robots
        are reserved from the players."""
        held = [
            f"{p.robot} (player {seat.player})"
            for p in program.robots
            if (seat := self.seats.of_robot(p.robot)) is not None
        ]
        if held:
            raise RunError(
                f"held by a game player: {', '.join(held)}; kick the player or wait for the game"
            )
        self.runner.start(program)
        self.seats.reserve((p.robot for p in program.robots), f"in a {program.kind} run")

    def progress(self) -> dict[str, Any]:
        """The run, the loaded mission's agents with their ready state (who holds the start), and
        the last finished run."""
        data = self.runner.progress()
        driven = {r["agent_id"] for r in data["robots"]}
        agents = []
        if self.plan is not None:
            for agent in sorted(self.mission.members):
                ready = self.mission.is_ready(agent)
                robot = self._robot_of.get(agent)
                agents.append({"agent_id": agent, "robot": robot, "ready": ready})
                running = data["state"] in ("running", "paused") and not data["released"]
                if running and not ready and agent not in driven:
                    data["holding_start"].append(robot)
        data["mission"] = (
            {"source": self.plan.source, "timed": self.plan.timed, "agents": agents}
            if self.plan is not None
            else None
        )
        last = self.last
        data["last_run"] = (
            {
                "name": last["name"],
                "outcome": last["record"]["outcome"],
                "image": f"/api/missions/runs/{last['name']}.png" if last["image"] else None,
            }
            if last is not None
            else None
        )
        return data

    def _finished(self, record: Record) -> None:
        """Give the run's robots back to the players; save its record in a worker thread (the
        loop goes on). A mission's end ends its go: the agents say ready again for the next."""
        self.seats.unreserve(p.robot for p in record.program.robots)
        if record.program.kind == "mission":
            self.mission.end_run()
        name = time.strftime("%Y%m%d-%H%M%S") + f"-{record.program.kind}"
        data = record.as_json()
        self.last = {"name": name, "record": data, "image": None}
        task = asyncio.get_running_loop().create_task(self._save(name, data))
        self._saving.add(task)
        task.add_done_callback(self._saving.discard)

    async def _save(self, name: str, data: dict[str, Any]) -> None:
        """Write the record files; a failure is logged, never raised."""
        try:
            _, image = await asyncio.to_thread(save_record, self.runs_dir, name, data)
        except OSError as err:
            _LOGGER.error("run record %s not saved: %s", name, err)
            return
        if self.last is not None and self.last["name"] == name:
            self.last["image"] = image

    def image_path(self, name: str) -> Path | None:
        """The saved image of run `name`, if it exists."""
        if self.last is None or self.last["name"] != name:
            return None
        image = self.last["image"]
        return image if isinstance(image, Path) and image.exists() else None

    async def close(self) -> None:
        """Stop the runner and finish writing records."""
        await self.runner.close()
        if self._saving:
            await asyncio.gather(*self._saving, return_exceptions=True)


def strokes_from_json(value: Any) -> list[Stroke]:
    """Strokes from a request body: a list of lists of [x, y] finite numbers, within limits."""
    if not isinstance(value, list) or not value:
        raise ValueError("strokes must be a non-empty list of strokes")
    if len(value) > MAX_STROKES:
        raise ValueError(f"at most {MAX_STROKES} strokes")
    strokes: list[Stroke] = []
    for i, stroke in enumerate(value, start=1):
        if not isinstance(stroke, list) or not 2 <= len(stroke) <= MAX_STROKE_POINTS:
            raise ValueError(f"stroke {i} must be a list of 2 to {MAX_STROKE_POINTS} points")
        points: list[tuple[float, float]] = []
        for j, p in enumerate(stroke, start=1):
            try:
                if not isinstance(p, list) or len(p) != 2:
                    raise NumberError("is not a pair")
                points.append((finite_number(p[0], 1000.0), finite_number(p[1], 1000.0)))
            except NumberError:
                raise ValueError(f"stroke {i} point {j} must be [x, y], finite metres") from None
        strokes.append(tuple(points))
    return strokes
