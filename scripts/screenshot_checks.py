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
# The overhead camera must run at this share of its configured rate at least.
FPS_SHARE = 0.9
# How a robot tracked by the camera shows in the console's Source column.
CAMERA_SOURCES = frozenset({"camera", "fused"})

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
    """The console's Robots table (Robot, x, y, yaw, Source, Age, Link, ...): every robot there,
    connected and tracked by the camera, not by odometry alone.
    """
    shown = {row[0]: row for row in rows}
    refusals = []
    for robot in robots:
        row = shown.get(robot)
        if row is None:
            refusals.append(Refusal("robot", f"{robot} is not on the console"))
            continue
        source, link = row[4], row[6]
        if source not in CAMERA_SOURCES:
            refusals.append(Refusal("robot tracking", f"{robot} shows source {source!r}"))
        if link != "connected":
            refusals.append(Refusal("robot link", f"{robot} shows link {link!r}"))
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
