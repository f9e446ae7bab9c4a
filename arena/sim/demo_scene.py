"""`python -m arena.sim.demo_scene DIR`: a looping synthetic arena for `make demo`."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from arena.sim.scenario import arena_toml, benchmark_spec, write_scene

# The patrolling robots of the benchmark layout repeat every 4 s (0.8 s drive, 1.2 s turn, twice),
# so 120 frames at 30 fps replay as one seamless loop.
LOOP_FRAMES = 120
FPS = 30.0


def write_demo_scene(root: Path, robots: int = 6, standing: int = 2) -> Path:
    """Render the demo scene into `root` unless it is already there; return its arena.toml."""
    config = root / "arena.toml"
    frames = root / "frames"
    if config.is_file() and frames.is_dir() and len(list(frames.glob("*.jpg"))) == LOOP_FRAMES:
        return config
    spec = benchmark_spec(robots, standing)
    write_scene(root, spec, LOOP_FRAMES, FPS)
    config.write_text(
        "# The demo arena: a synthetic overhead camera replaying a 4 s loop, robots on the floor.\n"
        + arena_toml(spec, "calibration.yaml", "frames", loop=True)
        + '\n[gateway]\nhost = "127.0.0.1"\n',
        encoding="utf-8",
    )
    return config


def main(argv: list[str] | None = None) -> int:
    """Write the scene (if missing) and print the path of its config."""
    parser = argparse.ArgumentParser(description="Write the looping demo scene into DIR")
    parser.add_argument("folder", type=Path)
    parser.add_argument("--robots", type=int, default=6, choices=range(1, 11), metavar="1..10")
    args = parser.parse_args(argv)
    print(write_demo_scene(args.folder, args.robots))
    return 0


if __name__ == "__main__":
    sys.exit(main())
