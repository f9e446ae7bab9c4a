"""Pure protocol pieces: line framing, message validation, port pool, clock sync."""

from __future__ import annotations

import pytest

from arena.robots.link import RobotRecord
from arena.robots.ports import PortPool
from arena.robots.protocol import (
    Hello,
    LineFramer,
    Odometry,
    Pong,
    ProtocolError,
    Status,
    encode,
    parse_line,
)
from arena.robots.state import ClockSync
from tests.robots_kit import make_config


def test_framer_joins_partial_lines_and_skips_blank_ones():
    framer = LineFramer(max_bytes=16)
    assert framer.feed(b'{"a"') == []
    assert framer.feed(b":1}\r\n\n  \n{") == [b'{"a":1}']
    assert framer.pending == 1
    assert framer.feed(b"}\n") == [b"{}"]


def test_framer_reports_an_overlong_line_once_and_keeps_memory_bounded():
    framer = LineFramer(max_bytes=16)
    out = []
    for _ in range(1000):
        out += framer.feed(b"x" * 1000)
        assert framer.pending <= 16
    out += framer.feed(b"yyy\n{}\n")
    assert out == [LineFramer.OVERLONG, b"{}"]


def test_framer_overlong_line_within_one_chunk():
    framer = LineFramer(max_bytes=4)
    assert framer.feed(b"123456\nab\n") == [LineFramer.OVERLONG, b"ab"]


@pytest.mark.parametrize(
    ("line", "reason"),
    [
        (b"\xff\xfe{}", "not UTF-8"),
        (b"{nope", "not valid JSON"),
        (b"[1, 2]", "must be a JSON object"),
        (b'{"x": 1}', "needs a string 'type'"),
        (b'{"type": "dance"}', "unknown message type 'dance'"),
        (b'{"type": "odometry", "t": 1, "omega_left": "1", "omega_right": 0}', "'omega_left'"),
        (b'{"type": "odometry", "t": NaN, "omega_left": 1, "omega_right": 0}', "not valid JSON"),
        (b'{"type": "odometry", "t": 1, "omega_left": 1e9, "omega_right": 0}', "beyond"),
        (b'{"type": "odometry", "t": true, "omega_left": 1, "omega_right": 0}', "'t'"),
        (b'{"type": "hello", "robot": ""}', "'robot'"),
        (b'{"type": "hello", "robot": "a", "protocol": 2}', "not supported"),
        (b'{"type": "hello", "robot": "a", "token": 5}', "'token'"),
        (b'{"type": "status", "battery": -1}', "battery"),
        (b'{"type": "pong", "id": "x"}', "'id'"),
        (b"[" * 100000 + b"]" * 100000, "not valid JSON"),
    ],
)
def test_bad_lines_are_rejected_with_a_reason(line, reason):
    with pytest.raises(ProtocolError, match=reason):
        parse_line(line)


def test_good_lines_parse_to_messages():
    odo = parse_line(b'{"type":"odometry","t":3,"omega_left":1.5,"omega_right":-2}')
    assert odo == Odometry(3.0, 1.5, -2.0)
    assert parse_line(b'{"type":"hello","robot":"r","token":"k"}') == Hello("r", 1, "k", None)
    assert parse_line(b'{"type":"status","battery":7.5,"extra":1}') == Status(7.5)
    assert parse_line(b'{"type":"pong","id":4}') == Pong(4)
    assert encode({"type": "stop"}) == b'{"type":"stop"}\n'


def test_port_pool_hands_out_each_port_once():
    pool = PortPool(range(5000, 5003))
    got = [pool.acquire() for _ in range(4)]
    assert got == [5000, 5001, 5002, None]
    pool.release(5001)
    assert pool.acquire() == 5001
    with pytest.raises(ValueError):
        pool.release(6000)
    pool.release(5000)
    with pytest.raises(ValueError):
        pool.release(5000)
    pool.remove(5002)
    assert pool.size == 2 and pool.free == 1


def test_clock_sync_uses_the_smallest_delay_and_follows_drift():
    sync = ClockSync(window_s=10.0)
    # Robot clock is 1000 s behind; one-way delays 5 ms, 2 ms, 30 ms.
    assert sync.to_server(0.0, 1000.005) == pytest.approx(1000.005)
    assert sync.to_server(0.1, 1000.102) == pytest.approx(1000.102)
    assert sync.to_server(0.2, 1000.230) == pytest.approx(1000.202)
    assert sync.offset == pytest.approx(1000.002)
    # The robot clock jumps 1 s ahead (drift); after a window the estimate follows.
    for i in range(40):
        robot_t = 20.0 + i * 0.5
        sync.to_server(robot_t, 1000.0 - 1.0 + robot_t + 0.003)
    assert sync.offset == pytest.approx(999.003)


def test_drive_commands_are_clamped_to_the_configured_maximum():
    config = make_config(["r1"], pool_size=1)
    record = RobotRecord(config.robots[0])
    message = record.drive_message(-99.0, 5.0, 99.0, now=10.0)
    assert message == {"type": "drive", "left": -20.0, "right": 5.0, "ttl_s": 2.0, "seq": 1}
    assert record.drive_message(0.0, 0.0, 0.0, now=10.0)["ttl_s"] == 0.05
    with pytest.raises(ValueError):
        record.drive_message(float("inf"), 0.0, 0.3, now=10.0)


def test_each_robot_is_clamped_to_its_own_configured_maximum():
    from pathlib import Path

    from arena.config import parse_config
    from tests.robots_kit import robot_table

    config = parse_config(
        {
            "robots": [
                robot_table("slow", 20, max_wheel_speed_rad_s=4.5),
                robot_table("fast", 21, max_wheel_speed_rad_s=30.0),
            ]
        },
        Path("test.toml"),
    )
    slow, fast = (RobotRecord(r) for r in config.robots)
    assert slow.drive_message(10.0, -10.0, 0.3, now=0.0)["left"] == 4.5
    assert slow.drive_message(10.0, -10.0, 0.3, now=0.0)["right"] == -4.5
    assert fast.drive_message(25.0, -40.0, 0.3, now=0.0)["left"] == 25.0
    assert fast.drive_message(25.0, -40.0, 0.3, now=0.0)["right"] == -30.0
