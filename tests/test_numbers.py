"""The one finite-number rule for values from outside, and the readers that share it."""

from __future__ import annotations

import math

import pytest

from arena.model.mission import MissionError, validate_path
from arena.model.numbers import MAX_EXACT_INT, NotANumberError, NumberError, finite_number
from arena.robots.protocol import ProtocolError, parse_line


@pytest.mark.parametrize("value", ["1", None, [1], {"x": 1}, True, False])
def test_what_is_not_a_number(value: object) -> None:
    with pytest.raises(NotANumberError, match=r"^must be a number$"):
        finite_number(value)


@pytest.mark.parametrize("value", [math.nan, math.inf, -math.inf, MAX_EXACT_INT + 1, -(10**400)])
def test_what_is_not_finite(value: object) -> None:
    with pytest.raises(NumberError, match=r"^must be finite$") as err:
        finite_number(value)
    assert not isinstance(err.value, NotANumberError)


def test_limits_and_the_float_it_returns() -> None:
    assert finite_number(3) == 3.0 and isinstance(finite_number(3), float)
    assert finite_number(-2.5, 2.5) == -2.5
    assert finite_number(MAX_EXACT_INT) == float(MAX_EXACT_INT)
    for value in (2.6, -3, 10**400, 1e300):
        with pytest.raises(NumberError, match=r"^must be within \+-2\.5$"):
            finite_number(value, 2.5)


def test_the_robot_protocol_and_mission_paths_use_it() -> None:
    big = "1" + "0" * 400
    with pytest.raises(ProtocolError, match=r"^'t' must be finite$"):
        parse_line(
            b'{"type": "odometry", "t": ' + big.encode() + b', "omega_left": 0, "omega_right": 0}'
        )
    with pytest.raises(ProtocolError, match=r"^'battery' must be a number$"):
        parse_line(b'{"type": "status", "battery": true}')
    with pytest.raises(MissionError, match="point 1 must hold numbers"):
        validate_path([(0.0, 0.0), ("1", 0.0)])
    with pytest.raises(MissionError, match="point 0 is outside"):
        validate_path([(10**400, 0.0)])
    assert validate_path([(1, 2)]) == ((1.0, 2.0),)
