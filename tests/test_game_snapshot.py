"""Snapshots are plain, compact Python types; GET /api/game has its documented shape; ticks are pure."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from arena.game import (
    GamePhase,
    Inputs,
    Obstacle,
    api_game,
    new_game,
    snapshot,
    step,
    world_snapshot,
)
from arena.model.types import Pose2D
from tests.game_kit import DT, aiming_bot, inputs, joins, place, run, running, settings

A = Pose2D(1.5, 1.0, 0.0)
ROOT = Path(__file__).resolve().parent.parent


def _plain(value: object) -> bool:
    """Only dict/list/str/int/float/bool/None all the way down."""
    if isinstance(value, dict):
        return all(isinstance(k, str) and _plain(v) for k, v in value.items())
    if isinstance(value, list):
        return all(_plain(v) for v in value)
    return value is None or type(value) in (str, int, float, bool)


def test_api_game_has_the_design_shape_in_every_phase() -> None:
    state = new_game(settings(), "game-7", 1)
    assert api_game(state) == {
        "state": "lobby", "round": 0, "score": 0, "players": [], "zombies": 0, "game_id": "game-7",
    }  # fmt: skip
    state = running(settings(), {"a": A})
    state = place(state, (0.5, 0.5), (2.5, 1.5))
    body = api_game(state)
    assert body["state"] == "running" and body["round"] == 1 and body["zombies"] == 2
    assert body["players"] == [{"robot": "a", "lives": 3, "alive": True, "kills": 0}]
    assert _plain(body)


def test_a_snapshot_is_plain_and_columnar_and_carries_what_clients_animate() -> None:
    game = settings(obstacles=(Obstacle.box(2.0, 1.0, 0.2, 0.4), Obstacle.cylinder(1.0, 1.5, 0.2)))
    state = running(game, {"a": A}, quiet=False)
    state, _ = run(state, aiming_bot("a", A), 6.0)
    snap = snapshot(state)
    assert _plain(snap)
    json.dumps(snap, allow_nan=False)
    zombies = snap["zombies"]
    n = len(zombies["id"])
    assert n > 0 and all(
        len(zombies[k]) == n for k in ("kind", "state", "x", "y", "heading", "phase", "hp")
    )
    assert set(zombies["state"]) <= {0, 1, 2, 3} and all(0 <= p <= 1 for p in zombies["phase"])
    assert len(snap["bullets"]["id"]) == len(state.bullets) > 0
    assert snap["players"][0]["pose"] == [1.5, 1.0, pytest.approx(A.yaw, abs=math.pi)]
    static = world_snapshot(state.world)
    assert _plain(static)
    assert [k["name"] for k in static["zombie_kinds"]] == ["walker", "runner", "brute"]
    assert static["zombie_states"] == ["spawn", "walk", "attack", "dying"]
    assert static["obstacles"][1] == {
        "type": "cylinder",
        "position": [1.0, 1.5],
        "size": 0.2,
        "height": 0.3,
    }
    assert len(json.dumps(snap)) < 40 * n + 2000  # compact: tens of bytes per zombie


def test_events_go_on_the_wire_as_plain_types() -> None:
    state = running(settings(), {"a": A}, quiet=False)
    _, events = run(state, aiming_bot("a", A), 8.0)
    kinds = {e.type for e in events}
    assert {"zombie_spawned", "shot"} <= kinds
    for event in events:
        wire = json.loads(json.dumps(event.to_wire()))
        assert wire["type"] == event.type


def test_a_tick_is_pure_old_states_stay_as_they_were() -> None:
    state = running(settings(), {"a": A})
    state = place(state, (0.5, 0.5), (2.5, 1.5))
    before = (state.zombies.x.copy(), state.t, state.players)
    after, _ = step(state, inputs({"a": A}, fire=["a"]), DT)
    assert (
        (state.zombies.x == before[0]).all() and state.t == before[1] and state.players == before[2]
    )
    assert not (after.zombies.x == before[0]).all()
    with pytest.raises(ValueError):
        after.zombies.x[0] = 9.0  # arrays in a state are read-only
    with pytest.raises(ValueError):
        step(state, Inputs(), -0.1)
    with pytest.raises(ValueError):
        step(state, Inputs(), math.nan)


def test_the_same_seed_and_inputs_replay_the_same_game() -> None:
    def play(seed: int) -> list[dict[str, object]]:
        state = running(settings(spawn_interval_s=0.3), {"a": A}, seed=seed, quiet=False)
        state, events = run(state, aiming_bot("a", A), 10.0)
        return [e.to_wire() for e in events]

    assert play(11) == play(11)
    assert play(11) != play(12)


def test_a_long_tick_is_cut_so_nothing_tunnels_through_a_wall() -> None:
    wall = Obstacle.box(2.0, 1.0, 0.02, 1.8)
    state = running(settings(obstacles=(wall,)), {"a": A})
    state, _ = step(state, inputs({"a": A}, fire=["a"]), DT)
    state, _ = step(state, inputs({"a": A}), 5.0)  # a 5 s hiccup
    assert state.t == pytest.approx(3 * DT + 0.25, abs=1e-9)
    assert len(state.bullets) == 0  # stopped at the wall, not flown through it
    lobby = new_game(settings(), "g", 1)
    lobby, _ = step(lobby, replace(inputs({"a": A}), joins=joins(["a"])), DT)
    assert lobby.phase is GamePhase.LOBBY and np.isclose(lobby.t, DT)


WARM_UP_CHECK = """
from arena.game import Obstacle, kernels, walk, warm_up
from arena.model.types import Pose2D
from tests.game_kit import aiming_bot, place, run, running, settings

used = {walk: ("advance",), kernels: ("shoot", "first_clear")}  # what the tick calls from Python
count = lambda: {n: len(getattr(m, n).signatures) for m, names in used.items() for n in names}
game = settings(obstacles=(Obstacle.box(2.0, 1.0, 0.2, 0.4), Obstacle.cylinder(1.0, 1.5, 0.2)))
state = running(game, {"a": Pose2D(1.5, 1.0, 0.0), "b": Pose2D(0.5, 0.5, 1.0)}, quiet=False)
assert not any(count().values()), count()
warm_up(state.world)
ready = count()
assert all(ready.values()), ready
state = place(state, (1.7, 1.0), (1.0, 0.5), (2.9, 1.9))
state, events = run(state, aiming_bot("a", Pose2D(1.5, 1.0, 0.0)), 9.0)
kinds = {e.type for e in events}
assert {"shot", "zombie_spawned", "pickup_spawned"} <= kinds, kinds
assert count() == ready, (ready, count())
print("ok")
"""


def test_warm_up_compiles_every_kernel_a_real_tick_uses() -> None:
    """In a fresh interpreter: after warm_up, a real game's ticks need no new compilation."""
    done = subprocess.run(
        [sys.executable, "-c", WARM_UP_CHECK], cwd=ROOT, capture_output=True, text=True, timeout=120
    )
    assert done.returncode == 0 and done.stdout.strip() == "ok", done.stdout + done.stderr
