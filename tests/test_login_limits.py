"""The operator login's guess limit against the real server: a burst of bodies sent at once, many
addresses at once, and the bounded table of addresses (arena.access.limits)."""

from __future__ import annotations

import asyncio
import json
from collections import Counter
from pathlib import Path

import aiohttp
import pytest
from aiohttp import ClientSession

from arena.access.limits import Slot, WindowLimit
from arena.app.keys import OPERATOR
from tests.http_kit import Served, served_config, serving
from tests.operator_kit import PASSWORD
from tests.polling import eventually

ATTACKER = "127.0.0.2"


@pytest.fixture
async def served(pg_database: str, tmp_path: Path):
    """The whole app as `arena serve` runs it, room for 128 connections per address."""
    config = served_config(tmp_path, server={"max_connections_per_address": 128})
    async with serving(config, pg_database) as server:
        yield server


class KeptAlive:
    """A raw keep-alive HTTP/1.1 connection that has had one request answered already."""

    def __init__(self, reader: asyncio.StreamReader, writer: asyncio.StreamWriter) -> None:
        self.reader, self.writer = reader, writer

    @classmethod
    async def open(cls, port: int, address: str) -> KeptAlive:
        reader, writer = await asyncio.open_connection("127.0.0.1", port, local_addr=(address, 0))
        conn = cls(reader, writer)
        writer.write(b"GET /api/operator/session HTTP/1.1\r\nHost: 127.0.0.1\r\n\r\n")
        status, _ = await conn.response()
        assert status == 200
        return conn

    def login_headers(self, body: bytes) -> None:
        self.writer.write(
            b"POST /api/operator/login HTTP/1.1\r\nHost: 127.0.0.1\r\n"
            b"Content-Type: application/json\r\n"
            b"Content-Length: " + str(len(body)).encode() + b"\r\n\r\n"
        )

    async def response(self) -> tuple[int, bytes]:
        head = await self.reader.readuntil(b"\r\n\r\n")
        status = int(head.split(b" ", 2)[1])
        length = next(
            int(line.split(b":", 1)[1])
            for line in head.split(b"\r\n")
            if line.lower().startswith(b"content-length:")
        )
        return status, await self.reader.readexactly(length)


def body(password: str) -> bytes:
    return json.dumps({"password": password}).encode()


async def test_a_burst_of_bodies_sent_at_once_is_limited_as_one_guess_after_another(
    served: Served,
) -> None:
    limit = served.app[OPERATOR].limit
    conns = await asyncio.gather(*(KeptAlive.open(served.port, ATTACKER) for _ in range(64)))
    wrong = [body(f"guess{i}") for i in range(63)]
    for conn, guess in zip(conns, wrong, strict=False):
        conn.login_headers(guess)
    # The slots are taken on the headers: the guesses over the limit are answered unread.
    answers = [asyncio.ensure_future(c.response()) for c in conns[:63]]
    over = 63 - limit.per_key
    await eventually(lambda: sum(a.done() for a in answers) == over, timeout_s=10)
    assert {a.result()[0] for a in answers if a.done()} == {429}
    # The right password arrives while the limit is used up by guesses not even compared yet.
    right = body(PASSWORD)
    conns[63].login_headers(right)
    assert (await conns[63].response())[0] == 429
    for conn, guess in zip(conns, wrong, strict=False):
        conn.writer.write(guess)
    conns[63].writer.write(right)
    evaluated = await asyncio.gather(*(a for a in answers if not a.done()))
    assert [status for status, _ in evaluated] == [401] * limit.per_key
    for conn in conns:
        conn.writer.close()


async def test_twenty_addresses_get_the_overall_limit_of_guesses_between_them(
    served: Served,
) -> None:
    limit = served.app[OPERATOR].limit
    addresses = [f"127.0.1.{i}" for i in range(1, 21)]

    async def guesses(address: str) -> Counter[int]:
        seen: Counter[int] = Counter()
        connector = aiohttp.TCPConnector(local_addr=(address, 0), limit=8)
        async with ClientSession(connector=connector) as http:

            async def one(n: int) -> int:
                url = f"{served.url}/api/operator/login"
                async with http.post(url, json={"password": f"{address}-{n}"}) as r:
                    return r.status

            for status in await asyncio.gather(*(one(n) for n in range(64))):
                seen[status] += 1
        return seen

    total: Counter[int] = Counter()
    for seen in await asyncio.gather(*(guesses(a) for a in addresses)):
        total.update(seen)
    assert total[401] <= limit.overall, total
    assert total[401] + total[429] == 64 * len(addresses), total
    # The operator, from an address of their own, waits too: the limit is everyone's.
    async with ClientSession() as http:
        url = f"{served.url}/api/operator/login"
        async with http.post(url, json={"password": PASSWORD}) as r:
            assert r.status == 429 and int(r.headers["Retry-After"]) > 0


def test_a_slot_is_taken_before_the_password_and_given_back_when_none_was_tried() -> None:
    now = [0.0]
    limit = WindowLimit(per_key=2, overall=3, window_s=60.0, clock=lambda: now[0])
    first, second = limit.reserve("a"), limit.reserve("a")
    assert isinstance(first, Slot) and isinstance(second, Slot)
    assert limit.reserve("a") == 60.0  # two guesses in flight: the third waits
    limit.release(second)  # that one had a malformed body
    assert isinstance(limit.reserve("a"), Slot)
    assert isinstance(limit.reserve("b"), Slot)
    now[0] = 10.0
    assert limit.reserve("c") == 50.0  # three from everyone: nobody else until the first expires
    now[0] = 60.0
    assert isinstance(limit.reserve("c"), Slot)


def test_a_full_table_forgets_the_oldest_address_not_everyone() -> None:
    now = [0.0]
    limit = WindowLimit(per_key=2, overall=1000, window_s=60.0, max_tracked=3, clock=lambda: now[0])
    for address in ("a", "b", "c"):
        for _ in range(2):
            assert isinstance(limit.reserve(address), Slot)
            now[0] += 1.0
        assert limit.reserve(address) > 0
    assert isinstance(limit.reserve("d"), Slot)
    assert limit.tracked() == 3
    assert isinstance(limit.reserve("a"), Slot)  # the oldest was forgotten...
    assert limit.reserve("c") > 0  # ...the others are still held
