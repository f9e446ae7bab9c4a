"""Log-line rate limiting: no input, however repeated, can fill the disk with the same line."""

from __future__ import annotations

import logging
import time
from collections.abc import Callable
from dataclasses import dataclass

INTERVAL_S = 10.0
BURST = 5  # lines per call site and interval that pass unchanged
MAX_SITES = 1024


@dataclass
class _Window:
    """What one call site logged in its current interval."""

    start: float
    passed: int = 0
    suppressed: int = 0


class RepeatFilter(logging.Filter):
    """Pass the first `burst` records of each call site per interval and drop the rest.

    A call site is the logger, level, file and line, so records that differ only in their
    arguments (a peer's address, an exception's text) count as repeats. The first record of a
    site after a suppressed stretch carries the count: `... [37 more like this in 10 s]`.
    """

    def __init__(
        self,
        interval_s: float = INTERVAL_S,
        burst: int = BURST,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        """Allow `burst` lines per call site every `interval_s` seconds."""
        super().__init__()
        self.interval_s = interval_s
        self.burst = burst
        self._clock = clock
        self._sites: dict[tuple[str, int, str, int], _Window] = {}
        self.suppressed = 0

    def filter(self, record: logging.LogRecord) -> bool:
        """Whether `record` is written; a passing record may gain the count of dropped ones."""
        key = (record.name, record.levelno, record.pathname, record.lineno)
        now = self._clock()
        window = self._sites.get(key)
        if window is None or now - window.start >= self.interval_s:
            if window is None and len(self._sites) >= MAX_SITES:
                self._sites.clear()
            self._sites[key] = _Window(start=now, passed=1)
            if window is not None and window.suppressed:
                span = now - window.start
                record.msg = (
                    f"{record.getMessage()} [{window.suppressed} more like this in {span:.0f} s]"
                )
                record.args = None
            return True
        if window.passed < self.burst:
            window.passed += 1
            return True
        window.suppressed += 1
        self.suppressed += 1
        return False


def rate_limited_handler() -> logging.Handler:
    """A stderr handler with the server's log format and a RepeatFilter."""
    handler = logging.StreamHandler()
    handler.setFormatter(logging.Formatter("%(asctime)s %(levelname)s %(name)s: %(message)s"))
    handler.addFilter(RepeatFilter())
    return handler
