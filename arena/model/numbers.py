"""The one rule for a number that arrives from outside (JSON, TOML, a file's cell)."""

from __future__ import annotations

import math

# Larger integers are not exact as floats, and far larger ones overflow them.
MAX_EXACT_INT = 2**53


class NumberError(ValueError):
    """A value that is no usable number; its message completes "<name> ...": "must be finite"."""


class NotANumberError(NumberError):
    """A value that is not a number at all (a string, a list, null, true or false)."""


def finite_number(value: object, limit: float = math.inf) -> float:
    """`value` as a float: an int or float (never a bool), finite and within +-`limit`.

    An integer beyond MAX_EXACT_INT counts as not finite: it is not exact as a float, and
    `math.isfinite` would raise OverflowError on one beyond the float range.
    """
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise NotANumberError("must be a number")
    if isinstance(value, float) and not math.isfinite(value):
        raise NumberError("must be finite")
    if abs(value) > limit:
        raise NumberError(f"must be within +-{limit:g}")
    if isinstance(value, int) and abs(value) > MAX_EXACT_INT:
        raise NumberError("must be finite")
    return float(value)
