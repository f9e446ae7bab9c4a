"""Mission files parsed in a worker process: the event loop never parses an untrusted file.

`parse_mission` starts `python -m arena.missions.parsing`, writes the request (one JSON line) and
the file's bytes to its stdin and reads one JSON answer from its stdout. The worker's address
space is capped (WORKER_MEMORY_BYTES) and it is killed when the parse runs past the limits' time:
a thread would not do, since a parse holding the GIL still slows every request on the loop. One
parse runs at a time (the missions service holds a lock around it). A process per parse costs about half a second of
start-up, and leaves nothing of a hostile file behind for the next one.
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import logging
import os
import resource
import sys
from collections.abc import Mapping
from dataclasses import asdict
from typing import Any

from arena.missions.files import (
    Area,
    FileLimits,
    MissionFileError,
    MissionPlan,
    Waypoint,
    check_format,
    load_mission,
    too_large,
)

_LOGGER = logging.getLogger(__name__)

WORKER_MEMORY_BYTES = 1024 * 1024 * 1024
MAX_ANSWER_BYTES = 64 * 1024 * 1024  # 10,000 points per agent as JSON, for every agent
STARTUP_TIMEOUT_S = 60.0  # an interpreter and openpyxl's imports, on a busy machine
READY = b"ready\n"


async def parse_mission(
    name: str,
    data: bytes,
    agents: Mapping[str, int],
    area: Area | None,
    limits: FileLimits,
) -> MissionPlan:
    """`load_mission` in a worker process, abandoned (and the worker killed) after
    `limits.timeout_s`; every refusal is a MissionFileError naming the limit."""
    check_format(name)
    if len(data) > limits.max_bytes:  # refused before a process is started for it
        raise MissionFileError(too_large(name, limits))
    request = {
        "name": name,
        "agents": dict(agents),
        "area": None if area is None else asdict(area),
        "limits": asdict(limits),
    }
    answer = await _run_worker(json.dumps(request).encode() + b"\n" + data, name, limits)
    return _plan(answer)


async def _run_worker(stdin: bytes, name: str, limits: FileLimits) -> dict[str, Any]:
    """Run one worker on `stdin`; its JSON answer, or a MissionFileError. The time limit counts
    from when the worker says it is ready (its imports done), so a busy machine's slow start-up
    does not refuse a good file."""
    proc = await asyncio.create_subprocess_exec(
        sys.executable,
        "-m",
        "arena.missions.parsing",
        stdin=asyncio.subprocess.PIPE,
        stdout=asyncio.subprocess.PIPE,
        stderr=asyncio.subprocess.PIPE,
    )
    assert proc.stdout is not None
    try:
        async with asyncio.timeout(STARTUP_TIMEOUT_S):
            ready = await proc.stdout.readexactly(len(READY))
        if ready != READY:
            raise asyncio.IncompleteReadError(ready, len(READY))
        async with asyncio.timeout(limits.timeout_s):
            out, err = await proc.communicate(stdin)
    except TimeoutError:
        _LOGGER.warning("mission file %r: parse abandoned after %g s", name, limits.timeout_s)
        raise MissionFileError(
            f"{name}: not read within {limits.timeout_s:g} s (missions.parse_timeout_s)"
        ) from None
    except asyncio.IncompleteReadError:
        raise MissionFileError(f"{name}: could not be read (the parser did not start)") from None
    finally:
        if proc.returncode is None:
            with contextlib.suppress(ProcessLookupError):
                proc.kill()
            await proc.wait()
    if proc.returncode != 0 or len(out) > MAX_ANSWER_BYTES:
        tail = err.decode(errors="replace").strip().splitlines()[-1:] or ["no output"]
        _LOGGER.warning("mission file %r: worker exit %s: %s", name, proc.returncode, tail[0])
        raise MissionFileError(
            f"{name}: could not be read (the parser ran out of memory or failed)"
        )
    try:
        answer = json.loads(out)
    except ValueError:
        raise MissionFileError(f"{name}: could not be read (the parser failed)") from None
    if "error" in answer:
        raise MissionFileError(str(answer["error"]))
    return dict(answer)


def _plan(answer: dict[str, Any]) -> MissionPlan:
    paths = {
        int(agent): tuple(Waypoint(x, y, t) for x, y, t in points)
        for agent, points in answer["paths"].items()
    }
    return MissionPlan(str(answer["source"]), paths)


def _work(raw: bytes) -> dict[str, Any]:
    header, _, data = raw.partition(b"\n")
    request = json.loads(header)
    area = request["area"]
    try:
        plan = load_mission(
            request["name"],
            data,
            request["agents"],
            None if area is None else Area(**area),
            FileLimits(**request["limits"]),
        )
    except MissionFileError as err:
        return {"error": str(err)}
    except MemoryError:
        return {"error": f"{request['name']}: too large to read"}
    paths = {str(a): [[w.x, w.y, w.t] for w in points] for a, points in plan.paths.items()}
    return {"source": plan.source, "paths": paths}


def main() -> None:
    """The worker: one request on stdin, one answer on stdout."""
    import openpyxl  # noqa: F401  (imported before the clock starts: see _run_worker)

    resource.setrlimit(resource.RLIMIT_AS, (WORKER_MEMORY_BYTES, WORKER_MEMORY_BYTES))
    sys.stdout.buffer.write(READY)
    sys.stdout.buffer.flush()
    answer = _work(sys.stdin.buffer.read())
    sys.stdout.buffer.write(json.dumps(answer).encode())
    sys.stdout.buffer.flush()
    os._exit(0)  # the answer is out: no interpreter teardown on the clock


if __name__ == "__main__":
    main()
