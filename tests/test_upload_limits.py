"""Mission uploads on the real server: limits from the config, decided before the work, a clear 400
or 413 naming the limit, and the event loop free while a worker process parses."""

from __future__ import annotations

import asyncio
import os
from pathlib import Path

import pytest
from aiohttp import ClientSession

from tests.http_kit import Served, served_config, serving
from tests.operator_kit import operator_cookie
from tests.upload_kit import (
    declaring,
    laughing_workbook,
    long_csv,
    not_xml_workbook,
    xlsx,
    zip_bomb,
)

MIB = 1024 * 1024


async def upload(server: Served, cookie: str, name: str, data: bytes) -> tuple[int, dict]:
    """POST a mission file as the operator; the status and the JSON answer."""
    async with (
        ClientSession(headers={"Cookie": cookie}) as http,
        http.post(f"{server.url}/api/missions?name={name}", data=data) as answer,
    ):
        return answer.status, await answer.json()


async def health_answers_while(server: Served, pending: asyncio.Task) -> int:
    """How many /health requests the server answered while `pending` was not done."""
    answered = 0
    async with ClientSession() as http:
        while not pending.done():
            async with http.get(f"{server.url}/health") as response:
                assert response.status == 200
            if not pending.done():
                answered += 1
    return answered


def worker_processes() -> list[int]:
    """Child processes of this one running the mission parser."""
    found = []
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            stat = (entry / "stat").read_text()
            cmdline = (entry / "cmdline").read_bytes()
        except OSError:
            continue
        ppid = int(stat.rsplit(")", 1)[1].split()[1])
        if ppid == os.getpid() and b"arena.missions.parsing" in cmdline:
            found.append(int(entry.name))
    return found


@pytest.fixture
async def served(pg_database: str, tmp_path: Path):
    """The whole app, default mission limits."""
    async with serving(served_config(tmp_path), pg_database) as server:
        yield server


async def test_a_workbook_declaring_a_huge_sheet_is_refused_while_the_server_serves(
    served: Served,
) -> None:
    cookie = await operator_cookie(served.url)
    bomb = declaring("A1:XFD100000")  # a few kB; openpyxl would walk 1.6 billion empty cells
    pending = asyncio.create_task(upload(served, cookie, "bomb.xlsx", bomb))
    answered = await health_answers_while(served, pending)
    status, body = await pending
    assert status == 400
    assert body["error"] == (
        "bomb.xlsx: the sheet declares 100000 x 16384 cells "
        "(at most 2000000: missions.max_file_cells)"
    )
    assert answered >= 1  # the parse ran in the worker while the loop went on
    assert worker_processes() == []


async def test_hostile_workbooks_and_drawings_get_a_400_saying_why(served: Served) -> None:
    cookie = await operator_cookie(served.url)
    cases = {
        "notxml.xlsx": (not_xml_workbook(), "notxml.xlsx: not a readable Excel .xlsx workbook ("),
        "laughs.xlsx": (
            laughing_workbook(),
            "laughs.xlsx: not a readable Excel .xlsx workbook (XML entities and DTDs are refused)",
        ),
        "bomb.xlsx": (
            zip_bomb(),
            "bomb.xlsx: unpacks to more than 64 MiB (missions.max_file_unzipped_bytes)",
        ),
        "rows.xlsx": (
            declaring("A1:C200000"),
            "rows.xlsx: the sheet declares 200000 rows (at most 160000: missions.max_file_rows)",
        ),
        "zip.xlsx": (b"PK\x03\x04" + b"\x00" * 64, "zip.xlsx: not an Excel .xlsx workbook"),
        "bad.json": (b'{"agents": {"1": [[0, 1e999999]]}}', "bad.json: agent 1 point 1: y"),
        "deep.json": (b"[" * 100_000 + b"]" * 100_000, "deep.json: not valid JSON"),
        "utf.csv": (b"agent,x,y\n\xff\xfe,1,1\n", "utf.csv: not UTF-8"),
    }
    for name, (data, reason) in cases.items():
        status, body = await upload(served, cookie, name, data)
        assert status == 400, (name, body)
        assert body["error"].startswith(reason), (name, body)
    good = xlsx([["agent", "x", "y"], [1, 0.1, 0.2], ["r2", 0.3, 0.4]])
    assert await upload(served, cookie, "good.xlsx", good) == (
        200,
        {"loaded": "good.xlsx", "timed": False, "points": {"1": 1, "2": 1}},
    )
    huge = int("9" * 400)
    async with (
        ClientSession(headers={"Cookie": cookie}) as http,
        http.post(f"{served.url}/api/drawings", json={"strokes": [[[0, 0], [huge, 1]]]}) as r,
    ):
        assert r.status == 400
        assert (await r.json())["error"] == "stroke 1 point 2 must be [x, y], finite metres"


async def test_a_2_mib_mission_fits_the_documented_4_mib_limit(served: Served) -> None:
    cookie = await operator_cookie(served.url)
    mission = long_csv(2 * MIB)
    status, body = await upload(served, cookie, "long.csv", mission)
    assert status == 200, body
    assert body["timed"] is True and sum(body["points"].values()) == mission.count(b"\n") - 1
    status, body = await upload(served, cookie, "big.csv", b"agent,x,y\n" + b" " * (4 * MIB))
    assert status == 413
    assert body["error"] == f"a body of {4 * MIB + 10} bytes is over the {4 * MIB} accepted here"


async def test_the_limits_come_from_the_config(pg_database: str, tmp_path: Path) -> None:
    config = served_config(
        tmp_path,
        missions={"max_file_bytes": MIB, "max_file_rows": 100},
    )
    async with serving(config, pg_database) as server:
        cookie = await operator_cookie(server.url)
        status, body = await upload(server, cookie, "long.csv", long_csv(2 * MIB))
        assert (status, body["error"]) == (
            413,
            f"a body of {len(long_csv(2 * MIB))} bytes is over the {MIB} accepted here",
        )
        status, body = await upload(server, cookie, "rows.csv", long_csv(20_000))
        assert (status, body["error"]) == (
            400,
            "rows.csv: more than 100 rows (missions.max_file_rows)",
        )


async def test_a_parse_past_the_time_limit_is_abandoned_and_its_worker_killed(
    pg_database: str, tmp_path: Path
) -> None:
    config = served_config(
        tmp_path,
        missions={"max_file_bytes": 64 * MIB, "max_file_rows": 1_048_576, "parse_timeout_s": 1},
    )
    async with serving(config, pg_database) as server:
        cookie = await operator_cookie(server.url)
        # About 4 s of parsing on this machine when nothing stops it.
        pending = asyncio.create_task(upload(server, cookie, "slow.csv", long_csv(32 * MIB)))
        answered = await health_answers_while(server, pending)
        status, body = await pending
        assert (status, body["error"]) == (
            400,
            "slow.csv: not read within 1 s (missions.parse_timeout_s)",
        )
        assert answered >= 1
        assert worker_processes() == []
        async with ClientSession() as http, http.get(f"{server.url}/health") as response:
            assert response.status == 200 and (await response.json())["status"] == "ok"
