"""What a page must show before `scripts/screenshots.py` keeps a picture of it: a product that works.

Each check reads the figures as the page shows them (table cells, the HUD's text) and returns
the refusals, empty when the picture may be kept. A busy machine makes the demo look broken
(camera fps 0, half-second latencies, robots on odometry); such a picture is never saved.
"""

from __future__ import annotations

import re
from collections.abc import Sequence
from dataclasses import dataclass

MAX_LATENCY_MS = 100.0
# The console's robot video counts from the capture: the demo's robot cameras take 100 ms
# (arena.sim.fpv.world.DEFAULT_LATENCY_S, as a phone's camera does) before the server has a frame.
MAX_CAPTURE_LATENCY_MS = 200.0
# The player view is a picture of the game: this many zombies standing in the robot's video.
MIN_ZOMBIES_IN_VIEW = 3
# The overhead camera must run at this share of its configured rate at least.
FPS_SHARE = 0.9
# How a robot tracked by the camera shows in the console's Source column, and its pose's age.
CAMERA_SOURCES = frozenset({"camera", "fused"})
MAX_POSE_AGE_S = 0.25
# A player in the game as the console's State column shows them (not frozen, out or dead).
PLAYING = frozenset({"playing", "ready"})
# The checks of figures a busy machine gets wrong (rate, latency, tracking), as opposed to those
# of what the pages show: `screenshots.py --rehearse` notes these and goes on.
FIGURES = frozenset(
    {
        "camera fps",
        "camera latency",
        "robot tracking",
        "robot age",
        "robot rtt",
        "video latency",
        "console video latency",
    }
)

_NUMBER = re.compile(r"[-+]?\d+(?:\.\d+)?")


@dataclass(frozen=True)
class Refusal:
    """One check that failed: which (`check`) and what the page showed (`reason`)."""

    check: str
    reason: str

    def __str__(self) -> str:
        """`check: reason`, one line."""
        return f"{self.check}: {self.reason}"


def number(text: str) -> float | None:
    """The first number in a cell ("29.8", "45 ms"), or None when it shows none ("–")."""
    match = _NUMBER.search(text)
    return float(match[0]) if match else None


def check_game(state: str) -> list[Refusal]:
    """`GET /api/game`'s state: a picture of the game is taken while one runs."""
    return [] if state == "running" else [Refusal("game", f"the game is {state!r}, not running")]


def check_floor(zombies: int) -> list[Refusal]:
    """`GET /api/game`'s zombies: the console's map shows a game with zombies in it (between
    two rounds there are none)."""
    return [] if zombies > 0 else [Refusal("zombies", "none on the floor now (between rounds)")]


def check_cameras(rows: Sequence[Sequence[str]], fps: float) -> list[Refusal]:
    """The console's Cameras table (Camera, Status, fps, Latency, ...): ok, at rate, on time."""
    if not rows:
        return [Refusal("camera", "no camera on the console")]
    refusals = []
    for name, status, fps_text, latency_text, *_ in rows:
        if status != "ok":
            refusals.append(Refusal("camera status", f"{name} shows {status!r}, not 'ok'"))
        shown = number(fps_text)
        if shown is None or shown < FPS_SHARE * fps:
            refusals.append(
                Refusal("camera fps", f"{name} at {fps_text} fps, configured {fps:g} fps")
            )
        latency = number(latency_text)
        if latency is None or latency >= MAX_LATENCY_MS:
            refusals.append(
                Refusal("camera latency", f"{name} {latency_text}, not under {MAX_LATENCY_MS:g} ms")
            )
    return refusals


def check_robots(rows: Sequence[Sequence[str]], robots: Sequence[str]) -> list[Refusal]:
    """The console's Robots table (Robot, x, y, yaw, Source, Age, Link, RTT, ...): every robot
    there, connected with a quick round trip, and tracked by the camera (not by odometry alone)
    with a fresh pose.
    """
    shown = {row[0]: row for row in rows}
    refusals = []
    for robot in robots:
        row = shown.get(robot)
        if row is None:
            refusals.append(Refusal("robot", f"{robot} is not on the console"))
            continue
        source, age_text, link, rtt_text = row[4], row[5], row[6], row[7]
        if source not in CAMERA_SOURCES:
            refusals.append(Refusal("robot tracking", f"{robot} shows source {source!r}"))
        age = number(age_text)
        if age is None or age > MAX_POSE_AGE_S:
            refusals.append(
                Refusal("robot age", f"{robot}'s pose is {age_text} old, not {MAX_POSE_AGE_S:g} s")
            )
        if link != "connected":
            refusals.append(Refusal("robot link", f"{robot} shows link {link!r}"))
        rtt = number(rtt_text)
        if rtt is None or rtt >= MAX_LATENCY_MS:
            refusals.append(
                Refusal(
                    "robot rtt", f"{robot}'s round trip {rtt_text}, not under {MAX_LATENCY_MS:g} ms"
                )
            )
    return refusals


def check_players(rows: Sequence[Sequence[str]]) -> list[Refusal]:
    """The console's Players table (Player, Robot, Browser, ..., State in the ninth cell):
    someone plays, every browser is connected, and nobody is frozen, out or dead."""
    if not rows:
        return [Refusal("players", "nobody in the game on the console")]
    refusals = []
    for row in rows:
        if row[2] != "connected":
            refusals.append(Refusal("player browser", f"{row[0]}'s browser is {row[2]!r}"))
        if row[8] not in PLAYING:
            refusals.append(Refusal("player state", f"{row[0]} on {row[1]} is {row[8]!r}"))
    return refusals


def check_console_video(caption: str, status: str) -> list[Refusal]:
    """The console's robot video: streaming, its latency (from the capture) under the limit."""
    refusals = []
    if not status.endswith("streaming"):
        refusals.append(Refusal("console video", f"it says {status!r}, not streaming"))
    shown = re.search(r"latency\s+(\d+)\s*ms", caption)
    if shown is None or float(shown[1]) >= MAX_CAPTURE_LATENCY_MS:
        limit = f"not under {MAX_CAPTURE_LATENCY_MS:g} ms"
        refusals.append(Refusal("console video latency", f"{caption!r}, {limit}"))
    return refusals


def check_player(latency_text: str, status_text: str) -> list[Refusal]:
    """The player HUD: "video N ms · input N ms" with the video under the limit, no trouble shown."""
    refusals = []
    video = re.search(r"video\s+(\S+)\s*ms", latency_text)
    latency = number(video[1]) if video else None
    if latency is None or latency >= MAX_LATENCY_MS:
        refusals.append(
            Refusal("video latency", f"the HUD shows {latency_text!r}, not under 100 ms")
        )
    if status_text.strip():
        refusals.append(Refusal("player status", f"the HUD says {status_text.strip()!r}"))
    return refusals


def check_view(zombies_in_view: int, frames_drawn: int) -> list[Refusal]:
    """The player view: the robot's video drawn, and zombies standing in it."""
    refusals = []
    if frames_drawn <= 0:
        refusals.append(Refusal("robot video", "no frame of the robot's camera drawn yet"))
    if zombies_in_view < MIN_ZOMBIES_IN_VIEW:
        refusals.append(
            Refusal("zombies", f"{zombies_in_view} in view, not {MIN_ZOMBIES_IN_VIEW} or more")
        )
    return refusals


def check_board(rows: Sequence[Sequence[str]], nicknames: Sequence[str]) -> list[Refusal]:
    """The kiosk's board rows (nickname, points): every registered nickname there, and a score
    that is not 0 (a game somebody played)."""
    shown = {name for name, _ in rows}
    refusals = [Refusal("board", f"{n!r} is not on the board") for n in nicknames if n not in shown]
    if not any((number(points) or 0) > 0 for name, points in rows if name in nicknames):
        refusals.append(Refusal("board", "no registered game scored more than 0"))
    return refusals


def check_kiosk(
    empty_shown: bool, games_text: str, board_rows: int, link: str = "connected"
) -> list[Refusal]:
    """The kiosk: connected, scores on the board, never "No scores" beside a count of games."""
    refusals = check_link("kiosk link", link)
    games = number(games_text)
    if empty_shown and games:
        refusals.append(Refusal("kiosk", f'"No scores" beside {games_text} games played'))
    elif board_rows == 0:
        refusals.append(Refusal("kiosk", "no score on the board"))
    return refusals


def check_link(check: str, state: str) -> list[Refusal]:
    """A page's own connection indicator: "connected", not "reconnecting…" or "disconnected"."""
    return [] if state == "connected" else [Refusal(check, f"the page shows {state!r}")]
