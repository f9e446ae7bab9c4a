"""Hits on robots (lives, invulnerability, jolts), shooting and scoring, bullets, pickups."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from arena.game import (
    GameOver,
    GameState,
    Jolt,
    Obstacle,
    PickupKind,
    PickupSpawned,
    PickupTaken,
    PlayerHit,
    PlayerOut,
    Shot,
    ZombieHit,
    ZombieKilled,
)
from arena.game.state import Pickup
from arena.model.types import Pose2D
from tests.game_kit import DT, inputs, of, place, run, running, settings

ROBOT = Pose2D(1.5, 1.0, 0.0)


def _touching(state: GameState, bearing: float) -> GameState:
    """A zombie right against the robot, at `bearing` from the robot's heading."""
    reach = state.settings.robot_radius_m + state.world.kind_radius[0]
    angle = ROBOT.yaw + bearing
    return place(
        state, (ROBOT.x + reach * math.cos(angle), ROBOT.y + reach * math.sin(angle)), speed=0.0
    )


def test_a_touch_costs_a_life_then_two_seconds_of_invulnerability_then_out() -> None:
    state = _touching(running(settings(), {"a": ROBOT}), 0.0)
    t0, lives = state.t, [(state.t, 3)]

    def watch(s: GameState) -> None:
        if s.players[0].lives != lives[-1][1]:
            lives.append((s.t, s.players[0].lives))

    state, events = run(state, inputs({"a": ROBOT}), 6.0, watch=watch)
    assert [e.lives for e in of(events, PlayerHit)] == [2, 1, 0]  # type: ignore[attr-defined]
    times = [t - t0 for t, _ in lives[1:]]
    assert times[0] == pytest.approx(DT, abs=1e-9)
    assert times[1] - times[0] == pytest.approx(2.0, abs=DT + 1e-9)
    assert times[2] - times[1] == pytest.approx(2.0, abs=DT + 1e-9)
    assert [e.reason for e in of(events, PlayerOut)] == ["lives"]  # type: ignore[attr-defined]
    assert len(of(events, GameOver)) == 1
    assert state.players[0].lives == 0 and not state.players[0].alive


@pytest.mark.parametrize(
    ("bearing", "sign_left", "sign_right"),
    [(0.0, -1, -1), (math.pi, 1, 1), (math.pi / 2, 1, -1), (-math.pi / 2, -1, 1)],
)
def test_a_hit_jolts_the_robot_away_from_the_zombie(
    bearing: float, sign_left: int, sign_right: int
) -> None:
    state = _touching(running(settings(), {"a": ROBOT}), bearing)
    _, events = run(state, inputs({"a": ROBOT}), DT)
    (hit,) = of(events, PlayerHit)
    assert hit.direction == pytest.approx(bearing if bearing != math.pi else math.pi, abs=1e-3)  # type: ignore[attr-defined]
    (jolt,) = of(events, Jolt)
    assert isinstance(jolt, Jolt) and jolt.robot == "a" and jolt.duration_s > 0
    assert np.sign(round(jolt.left, 6)) == sign_left and np.sign(round(jolt.right, 6)) == sign_right
    assert max(abs(jolt.left), abs(jolt.right)) == pytest.approx(state.settings.jolt_wheel_rad_s)


def test_a_jolt_stays_within_the_robots_wheel_limit() -> None:
    state = _touching(
        running(settings(jolt_wheel_rad_s=15.0), {"a": ROBOT}, max_wheel_rad_s=4.0), 0.3
    )
    _, events = run(state, inputs({"a": ROBOT}), DT)
    (jolt,) = of(events, Jolt)
    assert max(abs(jolt.left), abs(jolt.right)) == pytest.approx(4.0)  # type: ignore[attr-defined]


def _kill_points(round_number: int) -> tuple[int, int, int]:
    """Shoot a one-hit walker in front of the robot in `round_number`: (points, score, kills)."""
    state = running(settings(), {"a": ROBOT})
    state = replace(state, round=round_number)
    state = place(state, (ROBOT.x + 0.5, ROBOT.y), hp=1, speed=0.0)
    state, events = run(state, inputs({"a": ROBOT}, fire=["a"]), 0.5)
    (killed,) = of(events, ZombieKilled)
    assert killed.player == "p-a" and killed.kind == "walker"  # type: ignore[attr-defined]
    return killed.points, state.score, state.players[0].kills  # type: ignore[attr-defined]


def test_kills_score_more_in_later_rounds() -> None:
    walker = settings().zombie_kinds[0].points
    assert _kill_points(1) == (walker, walker, 1)
    assert _kill_points(3) == (3 * walker, 3 * walker, 1)


def test_bullets_fly_from_the_camera_and_take_hit_points_one_at_a_time() -> None:
    state = running(settings(), {"a": ROBOT}, camera_forward_m=0.07, camera_right_m=0.02)
    state = place(state, (ROBOT.x + 0.6, ROBOT.y - 0.02), hp=3, speed=0.0)
    state, events = run(state, inputs({"a": ROBOT}, fire=["a"]), 1.3)
    shots = of(events, Shot)
    assert (shots[0].x, shots[0].y) == (
        pytest.approx(ROBOT.x + 0.07),
        pytest.approx(ROBOT.y - 0.02),
    )  # type: ignore[attr-defined]
    assert [e.hp for e in of(events, ZombieHit)] == [2, 1]  # type: ignore[attr-defined]
    assert len(of(events, ZombieKilled)) == 1
    gaps = np.diff([round(e.bullet) for e in shots])  # type: ignore[attr-defined]
    assert len(shots) == 1 + int(1.3 / state.settings.fire_cooldown_s) and (gaps >= 1).all()


def test_bullets_stop_at_obstacles_and_at_the_bounds() -> None:
    wall = Obstacle.cylinder(2.0, 1.0, 0.2)
    state = running(settings(obstacles=(wall,)), {"a": ROBOT})
    state = place(state, (2.4, 1.0), hp=1, speed=0.0)  # hidden behind the pillar
    seen: list[float] = []
    state, events = run(
        state,
        inputs({"a": ROBOT}, fire=["a"]),
        2.0,
        watch=lambda s: seen.extend(s.bullets.x.tolist()),
    )
    assert of(events, Shot) and not of(events, ZombieHit) and not of(events, ZombieKilled)
    assert max(seen) < wall.x - wall.size_x / 2
    # Toward the bounds: a bullet ends at the edge, before its range.
    up = Pose2D(1.5, 1.0, math.pi / 2)
    state, _ = run(state, inputs({"a": up}, fire=["a"]), DT)
    state, _ = run(state, inputs({"a": up}), 1.0, watch=lambda s: seen.extend(s.bullets.y.tolist()))
    assert len(state.bullets) == 0 and max(seen) <= 2.0


def test_a_bullet_flies_its_range_and_no_further() -> None:
    game = settings(bullet_range_m=0.5)
    state = running(game, {"a": Pose2D(0.5, 1.0, 0.0)})
    state, _ = run(state, inputs({"a": Pose2D(0.5, 1.0, 0.0)}, fire=["a"]), DT)
    xs: list[float] = []
    state, _ = run(
        state,
        inputs({"a": Pose2D(0.5, 1.0, 0.0)}),
        1.0,
        watch=lambda s: xs.extend(s.bullets.x.tolist()),
    )
    assert len(state.bullets) == 0 and max(xs) <= 0.5 + 0.5 + 1e-9


def test_health_gives_back_a_life_up_to_the_start_and_rapid_fire_shortens_the_cooldown() -> None:
    state = running(settings(), {"a": ROBOT})
    state = replace(state, players=(replace(state.players[0], lives=2),))
    far = 1e9
    state = replace(
        state,
        pickups=(
            Pickup(900, PickupKind.HEALTH, ROBOT.x + 0.05, ROBOT.y, far),
            Pickup(901, PickupKind.RAPID_FIRE, ROBOT.x - 0.05, ROBOT.y, far),
        ),
    )
    state, events = run(state, inputs({"a": ROBOT}), DT)
    assert {(e.pickup, e.kind) for e in of(events, PickupTaken)} == {
        (900, "health"),
        (901, "rapid_fire"),
    }  # type: ignore[attr-defined]
    assert state.players[0].lives == 3 and state.pickups == ()
    state, events = run(state, inputs({"a": ROBOT}, fire=["a"]), 2.0)
    rapid = len(of(events, Shot))
    state = replace(state, players=(replace(state.players[0], rapid_until=0.0),))
    state, events = run(state, inputs({"a": ROBOT}, fire=["a"]), 2.0)
    normal = len(of(events, Shot))
    game = state.settings

    def ticked(cooldown: float) -> float:
        """Shots in 2 s when a shot waits for the first tick after the cooldown."""
        return 2.0 / (math.ceil(cooldown / DT - 1e-9) * DT)

    assert normal == pytest.approx(ticked(game.fire_cooldown_s), abs=1)
    assert rapid == pytest.approx(ticked(game.fire_cooldown_s * game.rapid_fire_factor), abs=1)
    assert rapid >= 2 * normal
    # Health at full lives stays at full lives.
    state = replace(state, pickups=(Pickup(902, PickupKind.HEALTH, ROBOT.x, ROBOT.y, far),))
    state, _ = run(state, inputs({"a": ROBOT}), DT)
    assert state.players[0].lives == 3


def test_pickups_spawn_away_from_robots_off_obstacles_and_expire() -> None:
    pillar = Obstacle.box(2.2, 1.0, 0.6, 0.6)
    poses = {"a": Pose2D(0.6, 0.6, 0.0), "b": Pose2D(1.5, 1.5, 0.0)}
    game = settings(
        obstacles=(pillar,), pickup_interval_s=0.2, pickup_lifetime_s=0.5, max_pickups=2
    )
    state = running(game, poses)
    state = replace(state, next_pickup_at=state.t)
    live: list[int] = []
    state, events = run(state, inputs(poses), 20.0, watch=lambda s: live.append(len(s.pickups)))
    spawned = of(events, PickupSpawned)
    assert len(spawned) >= 20
    assert {e.kind for e in spawned} == {"health", "rapid_fire"}  # type: ignore[attr-defined]
    for e in spawned:
        assert min(math.hypot(e.x - p.x, e.y - p.y) for p in poses.values()) >= 0.8  # type: ignore[attr-defined]
        outside = math.hypot(max(abs(e.x - 2.2) - 0.3, 0), max(abs(e.y - 1.0) - 0.3, 0))  # type: ignore[attr-defined]
        assert outside >= game.pickup_radius_m
        assert 0 < e.x < 3 and 0 < e.y < 2  # type: ignore[attr-defined]
    assert max(live) <= 2 and of(events, PickupTaken) == []


def test_a_robot_driven_past_the_edge_is_still_reached_and_shoots_into_the_field() -> None:
    # The bounds are 3 m x 2 m from (0, 0); this robot stands 8 cm beyond the left edge.
    outside = Pose2D(-0.08, 1.0, 0.0)
    state = place(running(settings(), {"a": outside}), (0.6, 1.0), hp=1, speed=0.0)
    state, events = run(state, inputs({"a": outside}, fire=["a"]), 1.0)
    assert len(of(events, ZombieKilled)) == 1  # the shot entered the field and hit
    assert state.poses["p-a"] == outside  # the snapshot still shows where the robot really is

    state = place(state, (0.5, 1.0), speed=0.3)
    state, events = run(
        state, inputs({"a": outside}), 4.0, until=lambda s, e: bool(of(e, PlayerHit))
    )
    assert len(of(events, PlayerHit)) == 1  # the zombie walked to the edge and bit
