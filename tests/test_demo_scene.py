"""The looping demo scene that `make demo` serves."""

from __future__ import annotations

from pathlib import Path

import pytest

from arena.config import load_config
from arena.sim import demo_scene


def test_demo_scene_is_written_once_and_loads_as_a_looping_local_arena(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setattr(demo_scene, "LOOP_FRAMES", 3)  # the real loop is 120 frames
    path = demo_scene.write_demo_scene(tmp_path / "scene", robots=3)
    config = load_config(path)
    assert [c.loop for c in config.cameras] == [True]
    assert config.cameras[0].source == "frames"
    assert config.gateway.host == "127.0.0.1"  # the demo listens on loopback only
    assert [r.name for r in config.robots] == ["r1", "r2", "r3"]
    frames = sorted((tmp_path / "scene" / "frames").glob("*.jpg"))
    assert len(frames) == 3
    stamp = frames[0].stat().st_mtime_ns
    assert demo_scene.write_demo_scene(tmp_path / "scene", robots=3) == path
    assert frames[0].stat().st_mtime_ns == stamp  # reused, not rendered again
