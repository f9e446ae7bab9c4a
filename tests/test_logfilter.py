"""Log-line rate limiting: repeats of one call site are dropped and counted, others pass."""

from __future__ import annotations

import io
import logging

from arena.cli.logfilter import RepeatFilter


class Clock:
    """A hand-moved clock."""

    def __init__(self) -> None:
        """Start at zero."""
        self.now = 0.0

    def __call__(self) -> float:
        """The current time."""
        return self.now


def logger_with_filter(clock: Clock) -> tuple[logging.Logger, io.StringIO, RepeatFilter]:
    """A private logger writing to a string through a RepeatFilter."""
    out = io.StringIO()
    handler = logging.StreamHandler(out)
    repeat = RepeatFilter(interval_s=10.0, burst=3, clock=clock)
    handler.addFilter(repeat)
    logger = logging.getLogger(f"test.logfilter.{id(out)}")
    logger.propagate = False
    logger.addHandler(handler)
    logger.setLevel(logging.INFO)
    return logger, out, repeat


def accept_failed(logger: logging.Logger, peer: int) -> None:
    """One call site that logs a traceback."""
    try:
        raise OSError(24, "Too many open files")
    except OSError:
        logger.exception("accept failed for peer %d", peer)


def test_a_flood_from_one_call_site_writes_a_few_lines_and_then_one_count() -> None:
    clock = Clock()
    logger, out, repeat = logger_with_filter(clock)
    for i in range(100_000):
        accept_failed(logger, i)
    logger.warning("something else")  # another call site is not affected
    text = out.getvalue()
    assert text.count("accept failed") == 3
    assert text.count("Traceback") == 3
    assert "something else" in text
    assert repeat.suppressed == 100_000 - 3
    assert len(text) < 2000

    clock.now = 10.5
    accept_failed(logger, 7)
    lines = out.getvalue().splitlines()
    assert "accept failed for peer 7 [99997 more like this in 10 s]" in lines
    accept_failed(logger, 8)
    assert "accept failed for peer 8" in out.getvalue().splitlines()


def test_quiet_call_sites_are_never_dropped() -> None:
    clock = Clock()
    logger, out, repeat = logger_with_filter(clock)
    for i in range(20):
        clock.now = i * 4.0  # three lines per 10 s window at most
        logger.info("tick %d", i)
    assert out.getvalue().count("tick") == 20
    assert repeat.suppressed == 0
