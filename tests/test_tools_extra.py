"""Tools without the `tools` extra: one line naming what to install, exit 2, nothing written."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from arena.cli.extras import TOOLS

REPO = Path(__file__).resolve().parent.parent
# Runs the CLI with the named modules made unimportable (`sys.modules[name] = None`), as if the
# extra were not installed.
WITHOUT = (
    "import sys; names, argv = sys.argv[1].split(','), sys.argv[2:]\n"
    "for name in names: sys.modules[name] = None\n"
    "from arena.__main__ import main; sys.exit(main(argv))"
)


def run_without(modules: str, *args: str) -> subprocess.CompletedProcess[str]:
    """Run `arena ARGS` with `modules` (comma-separated) missing."""
    return subprocess.run(
        [sys.executable, "-c", WITHOUT, modules, *args],
        capture_output=True, text=True, timeout=60, cwd=REPO, check=False,
    )  # fmt: skip


@pytest.mark.parametrize(
    ("modules", "args", "needs"),
    [
        ("matplotlib", ["track", "frames", "--config", "arena.toml", "--out", "p.jsonl",
                        "--plot", "p.png"], "arena track --plot needs matplotlib"),
        ("fpdf", ["calibrate", "markers", "--ids", "1-2", "--size-mm", "40"],
         "arena calibrate markers needs fpdf2"),
        ("fpdf", ["calibrate", "board", "chessboard:9x6:25mm"], "arena calibrate board needs fpdf2"),
        ("tqdm", ["calibrate", "run", "views", "--board", "chessboard:9x6:25mm"],
         "arena calibrate run needs tqdm"),
        ("PIL", ["calibrate", "run", "views", "--board", "chessboard:9x6:25mm"],
         "arena calibrate run needs pillow"),
    ],
)  # fmt: skip
def test_a_tool_without_its_extra_says_what_to_install(
    tmp_path: Path, modules: str, args: list[str], needs: str
) -> None:
    args = [str(tmp_path / a) if a in {"p.jsonl", "p.png"} else a for a in args]
    if args[:2] == ["calibrate", "markers"] or args[:2] == ["calibrate", "board"]:
        args += ["--out", str(tmp_path)]
    result = run_without(modules, *args)
    assert result.returncode == 2, result
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1, result.stderr
    assert lines[0].startswith(
        f"arena: {needs} (the tools extra): pip install 'arena-robots[tools]'"
    )
    assert list(tmp_path.iterdir()) == []  # nothing half-written


def test_the_server_is_built_without_the_tools(tmp_path: Path) -> None:
    build = (
        "import sys\n"
        f"for name in {tuple(TOOLS)!r}: sys.modules[name] = None\n"
        "from pathlib import Path\n"
        "from arena.app import build_app\n"
        "from arena.config import parse_config\n"
        "root = Path(sys.argv[1])\n"
        "build_app(parse_config({'server': {'data_dir': str(root)}}, root / 'arena.toml'))\n"
        "import arena.cli.serve\n"
        "print('built')"
    )
    result = subprocess.run(
        [sys.executable, "-c", build, str(tmp_path)],
        capture_output=True, text=True, timeout=60, cwd=REPO, check=False,
    )  # fmt: skip
    assert result.returncode == 0 and result.stdout.strip() == "built", result.stderr
