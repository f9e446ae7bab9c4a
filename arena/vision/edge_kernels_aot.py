"""The edge fit's kernels compiled ahead of time: `python -m arena.vision.edge_kernels_aot`.

numba.pycc compiles arena.vision.edge_kernels' functions, for the argument types
arena.vision.edges passes, into an extension module beside them that needs neither numba nor
LLVM to load (`make setup` runs this). Its name carries a digest of edge_kernels.py's source
and of the CPU's features (`aot_module_name`), so a build older than the source, or made on
another CPU, is never loaded: edges falls back to numba's JIT until the next build. The machine
code is for this CPU, as the JIT's is (for the architecture's generic CPU the edge fit took 12 %
longer); its results are the JIT's to the last bit (tested).
"""

from __future__ import annotations

import argparse
import sys
import warnings
from pathlib import Path

from arena.vision.edges import aot_module_name, cpu_features

HERE = Path(__file__).resolve().parent
_QUADS = "f8[:,:,::1]"
SIGNATURES = {
    "profile_maps": f"UniTuple(f4[:,::1], 2)({_QUADS}, f8[::1], i8, f8[::1])",
    "edge_points": f"Tuple((f8[:,:,:,::1], b1[:,:,::1]))(u1[:,::1], {_QUADS}, f8[::1], i8, f8[::1])",
    "fit_lines": "Tuple((f8[:,:,::1], f8[:,:,::1], b1[:,::1]))(f8[:,:,:,::1], b1[:,:,::1])",
}


def build(output_dir: Path = HERE, name: str | None = None) -> Path:
    """Compile the kernels into `output_dir` (older builds there removed); the module's path."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # pycc's pending-deprecation notice
        from numba.pycc import CC

        from arena.vision import edge_kernels

    name = name or aot_module_name()
    for old in output_dir.glob("_edge_kernels_*"):
        old.unlink()
    compiler = CC(name)
    compiler.output_dir = str(output_dir)
    if cpu_features():  # known, so part of the name: compiled for this CPU
        compiler.target_cpu = "host"
    compiler.verbose = False
    for function, signature in SIGNATURES.items():
        compiler.export(function, signature)(getattr(edge_kernels, function).py_func)
    compiler.compile()
    (built,) = output_dir.glob(f"{name}.*")
    return built


def main() -> None:
    """Build beside arena/vision/edge_kernels.py (or into --out) and say where."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=HERE, help="folder of the built module")
    args = parser.parse_args()
    print(f"edge kernels compiled ahead of time: {build(args.out)}", file=sys.stderr)


if __name__ == "__main__":
    main()
