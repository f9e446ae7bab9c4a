"""The game as plain Python types for the wire: compact snapshots, the static world, /api/game."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np
import numpy.typing as npt

from arena.game.settings import Shape
from arena.game.state import GameState, Player, World, ZombieState
from arena.model.jsonable import tracked_pose_fields
from arena.model.types import Pose2D

ZOMBIE_STATES = tuple(s.name.lower() for s in ZombieState)
"""Names of the zombie states, indexed by the numbers a snapshot's `zombies.state` holds."""


def _mm(values: npt.NDArray[np.float64]) -> list[float]:
    """Metres rounded to millimetres (or radians to 1e-3)."""
    result: list[float] = np.round(values, 3).tolist()
    return result


def api_game(state: GameState) -> dict[str, Any]:
    """`GET /api/game`: the public summary of the game."""
    return {
        "state": state.phase.value,
        "round": state.round,
        "score": state.score,
        "players": [
            {"robot": p.robot, "lives": p.lives, "alive": p.alive, "kills": p.kills}
            for p in state.players
        ],
        "zombies": int(np.count_nonzero(state.zombies.state != int(ZombieState.DYING))),
        "game_id": state.game_id,
    }


def _player(
    player: Player, pose: Pose2D | None, t: float, times: tuple[float, float | None] | None
) -> dict[str, Any]:
    pose_t, seen_t = (None, None) if pose is None or times is None else times
    return {
        "id": player.id,
        "robot": player.robot,
        "lives": player.lives,
        "alive": player.alive,
        "kills": player.kills,
        "score": player.score,
        "ready": player.ready,
        "out": player.out,
        "frozen": player.frozen,
        "away": player.away_since is not None,
        "invulnerable": t < player.invulnerable_until,
        "rapid_fire": t < player.rapid_until,
        **tracked_pose_fields(pose, pose_t, seen_t),
    }


def snapshot(
    state: GameState, pose_times: Mapping[str, tuple[float, float | None]] | None = None
) -> dict[str, Any]:
    """Everything that changes, compact: zombies and bullets as columns, kinds as indices.

    `pose_times`: per player, the time its pose is for and the capture time of the newest camera
    frame in it (server monotonic seconds), sent as the player's `pose_t` and `seen_t`.
    """
    times = pose_times or {}
    t = state.t
    z, b = state.zombies, state.bullets
    countdown = (
        None if state.countdown_until is None else round(max(0.0, state.countdown_until - t), 2)
    )
    pause = None if state.pause_until is None else round(max(0.0, state.pause_until - t), 2)
    return {
        "t": round(t, 3),
        "tick": state.tick,
        "game_id": state.game_id,
        "state": state.phase.value,
        "round": state.round,
        "score": state.score,
        "countdown_s": countdown,
        "next_round_s": pause,
        "players": [_player(p, state.poses.get(p.id), t, times.get(p.id)) for p in state.players],
        "zombies": {
            "id": z.id.tolist(),
            "kind": z.kind.tolist(),
            "state": z.state.tolist(),
            "x": _mm(z.x),
            "y": _mm(z.y),
            "heading": _mm(z.heading),
            "phase": _mm(z.phase),
            "hp": z.hp.tolist(),
        },
        "bullets": {
            "id": b.id.tolist(),
            "x": _mm(b.x),
            "y": _mm(b.y),
            "heading": _mm(np.arctan2(b.dy, b.dx)),
        },
        "pickups": [
            {
                "id": p.id,
                "kind": p.kind.value,
                "x": p.x,
                "y": p.y,
                "ttl_s": round(p.expires_at - t, 2),
            }
            for p in state.pickups
        ],
    }


def world_snapshot(world: World) -> dict[str, Any]:
    """The static part, sent once on join: bounds, obstacles, zombie kinds and state names."""
    settings = world.settings
    b = settings.bounds
    return {
        "bounds": {"x_min": b.x_min, "y_min": b.y_min, "x_max": b.x_max, "y_max": b.y_max},
        "obstacles": [
            {
                "type": o.shape.value,
                "position": [o.x, o.y],
                "size": [o.size_x, o.size_y] if o.shape is Shape.BOX else o.size_x,
                "height": o.height,
            }
            for o in settings.obstacles
        ],
        "zombie_kinds": [
            {"name": k.name, "radius": k.radius_m, "speed": k.speed_m_s, "hp": k.hp}
            for k in settings.zombie_kinds
        ],
        "zombie_states": list(ZOMBIE_STATES),
        "robot_radius": settings.robot_radius_m,
        "pickup_radius": settings.pickup_radius_m,
        "lives": settings.lives,
        "tick_hz": settings.tick_hz,
    }
