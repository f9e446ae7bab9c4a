"""A camera that sees markers of another dictionary than the configured one says which."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

from arena.config import load_config
from arena.sim.overhead.scenario import arena_toml, benchmark_spec
from arena.sim.overhead.scene import FloorMarker, SceneRenderer
from arena.vision.processor import FrameProcessor


def _processor(
    tmp_path: Path, printed: str, configured: str, frame: str, origin: int = 10
) -> tuple:
    """Frames of markers printed from `printed`, a config that says `configured` (and `origin`
    for the origin marker's id)."""
    floor = (FloorMarker(10, 0.0, 0.0, 0.15),)
    spec = replace(benchmark_spec(robots=3, standing=3), dictionary=printed, floor_markers=floor)
    renderer = SceneRenderer(spec)
    renderer.model.save(tmp_path / "calibration.yaml")
    config_path = tmp_path / "arena.toml"
    said = replace(spec, dictionary=configured, floor_markers=(FloorMarker(origin, 0, 0, 0.15),))
    text = arena_toml(said, "calibration.yaml", "frames", frame=frame)
    config_path.write_text(text)
    config = load_config(config_path)
    return FrameProcessor(config, config.cameras[0]), renderer.encode(renderer.render(0.0))


def test_seed001_markers_with_the_default_dictionary_are_named(tmp_path: Path) -> None:
    """Seed 001's 3x3 markers, arena.toml left at DICT_4X4_1000: the status names DICT_3X3_32."""
    processor, jpeg = _processor(tmp_path, "DICT_3X3_32", "DICT_4X4_1000", "origin_marker")
    result = processor.process_encoded(jpeg, 0.0, 0)
    assert result.status == "waiting for floor markers"
    assert result.detail.startswith(
        "origin marker 10 of DICT_4X4_1000; the camera sees DICT_3X3_32"
    )
    assert "ids 10, 11, 12, 13" in result.detail and "check markers.dictionary" in result.detail


def test_the_camera_frame_names_the_dictionary_too(tmp_path: Path) -> None:
    """The same with world.frame = "camera", waiting for the robots' markers."""
    processor, jpeg = _processor(tmp_path, "DICT_4X4_1000", "DICT_3X3_32", "camera")
    result = processor.process_encoded(jpeg, 0.0, 0)
    assert result.detail.startswith("robot markers 11, 12, 13 of DICT_3X3_32 (world frame camera)")
    assert "the camera sees DICT_4X4_1000 markers (ids 10, 11, 12, 13)" in result.detail


def test_no_hint_while_configured_markers_are_in_view(tmp_path: Path) -> None:
    """The robots' markers are seen, only the origin marker is not (its id is wrong): the
    dictionary is right, and nothing else is said."""
    processor, jpeg = _processor(tmp_path, "DICT_4X4_1000", "DICT_4X4_1000", "origin_marker", 9)
    result = processor.process_encoded(jpeg, 0.0, 0)
    assert (result.status, result.detail) == (
        "waiting for floor markers",
        "origin marker 9 of DICT_4X4_1000",
    )
