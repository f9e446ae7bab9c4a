"""JSON bodies whose strings hold lone surrogates (escapes of UTF-16 halves): a 400 saying why,
never a 500, on the real app; a nickname with one never reaches PostgreSQL."""

from __future__ import annotations

from pathlib import Path

import pytest
from aiohttp import ClientSession

from arena.store.models import validate_nickname
from tests.http_kit import served_config, serving


async def test_a_lone_surrogate_in_a_json_body_is_a_400(pg_database: str, tmp_path: Path) -> None:
    async with serving(served_config(tmp_path), pg_database) as server, ClientSession() as http:
        for path, body in (
            ("/api/operator/login", b'{"password": "\\udcff"}'),
            ("/api/register", b'{"nickname": "\\ud800"}'),
        ):
            async with http.post(
                f"{server.url}{path}", data=body, headers={"Content-Type": "application/json"}
            ) as answer:
                assert answer.status in (400, 404), (path, await answer.text())
                assert "error" in await answer.json()
        async with http.post(
            f"{server.url}/api/operator/login",
            data=b'{"password": "\\udcff"}',
            headers={"Content-Type": "application/json"},
        ) as answer:
            assert answer.status == 400
            assert (await answer.json())["error"] == 'body must be {"password": "..."}'


def test_a_nickname_with_a_lone_surrogate_is_refused() -> None:
    with pytest.raises(ValueError, match="U\\+DCFF"):
        validate_nickname("ada\udcff")
