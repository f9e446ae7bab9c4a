"""A renderer in a child process: built once, called many times, errors said, nothing left over."""

from __future__ import annotations

import operator
import os
from pathlib import Path

import pytest

from arena.model.types import Pose2D
from arena.sim.render_worker import RenderError, RenderWorker


def _alive(pid: int) -> bool:
    """Whether `pid` runs (a zombie child counts as gone)."""
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0] != "Z"
    except OSError:
        return False


def test_a_worker_answers_each_call_from_the_renderer_it_built_once() -> None:
    worker = RenderWorker(operator.attrgetter, "x", "yaw")  # render(pose) -> (x, yaw)
    worker.start()
    pid = worker.pid
    assert pid is not None and pid != os.getpid() and _alive(pid)
    try:
        assert worker(Pose2D(1.5, 2.0, 0.25)) == (1.5, 0.25)
        assert worker(Pose2D(-3.0, 0.0, 1.0)) == (-3.0, 1.0)
        # A render that raises is said, with its reason; the next call works.
        with pytest.raises(RenderError, match="AttributeError"):
            worker("not a pose")
        assert worker(Pose2D(0.0, 0.0, 0.5)) == (0.0, 0.5)
        assert worker.calls == 5  # the setup and four requests
    finally:
        worker.close()
    assert not _alive(pid) and worker.pid is None
    with pytest.raises(RenderError, match="not running"):
        worker(Pose2D(0.0, 0.0, 0.0))
    worker.close()  # twice is harmless


def test_a_setup_that_fails_raises_its_traceback_and_leaves_no_process() -> None:
    worker = RenderWorker(operator.attrgetter, 42)  # attrgetter(42): TypeError in the child
    with pytest.raises(RenderError, match="TypeError"):
        worker.start()
    assert worker.pid is None


def test_a_child_that_died_is_an_error_not_a_hang() -> None:
    worker = RenderWorker(operator.itemgetter, 0)
    worker.start()
    pid = worker.pid
    assert pid is not None
    try:
        assert worker("ab") == "a"
        os.kill(pid, 9)
        with pytest.raises(RenderError, match="ended"):
            worker("cd")
    finally:
        worker.close()
    assert not _alive(pid)


def test_a_worker_renders_at_the_niceness_it_was_given() -> None:
    with pytest.raises(ValueError, match=r"0\.\.19"):
        RenderWorker(operator.itemgetter, 0, nice=-1)  # never above the server
    worker = RenderWorker(operator.itemgetter, 0, nice=5)
    worker.start()
    pid = worker.pid
    assert pid is not None
    try:
        assert worker("xy") == "x"  # the setup has run: the child has its niceness
        nice = int(Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[16])
        assert nice == min(19, os.nice(0) + 5)
    finally:
        worker.close()
