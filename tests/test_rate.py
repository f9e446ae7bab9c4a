"""The token bucket every rate limit of the server uses."""

from __future__ import annotations

import pytest

from arena.model.rate import TokenBucket


def test_a_full_bucket_gives_its_burst_at_once_then_waits_for_the_rate() -> None:
    bucket = TokenBucket(rate_hz=8.0, burst=3, now=100.0)
    assert [bucket.take(100.0) for _ in range(3)] == [0.0, 0.0, 0.0]
    assert bucket.take(100.0) == 0.125  # one token comes every 1/8 s
    assert bucket.take(100.0625) == 0.0625
    assert bucket.take(100.125) == 0.0


def test_a_long_pause_refills_no_more_than_the_burst() -> None:
    bucket = TokenBucket(rate_hz=2.0, burst=2, now=0.0)
    bucket.take(0.0)
    bucket.take(0.0)
    assert [bucket.take(3600.0) for _ in range(3)] == [0.0, 0.0, pytest.approx(0.5)]


def test_sustained_takes_follow_the_rate() -> None:
    bucket = TokenBucket(rate_hz=64.0, burst=1, now=0.0)
    taken = sum(bucket.take(i / 256) == 0.0 for i in range(257))  # tried at 256 Hz for 1 s
    assert taken == 65  # the first token, then 64 a second


def test_a_clock_that_steps_back_adds_nothing() -> None:
    bucket = TokenBucket(rate_hz=1.0, burst=1, now=10.0)
    bucket.take(10.0)
    assert bucket.take(5.0) == pytest.approx(1.0)


@pytest.mark.parametrize(("rate", "burst"), [(0.0, 1), (-1.0, 1), (1.0, 0.5)])
def test_a_bucket_that_could_never_give_is_refused(rate: float, burst: float) -> None:
    with pytest.raises(ValueError, match="rate_hz > 0 and burst >= 1"):
        TokenBucket(rate, burst, 0.0)
