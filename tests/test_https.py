"""HTTPS: `server.tls_cert`/`tls_key` checked at load, the self-signed pair `arena init --tls`
writes, and `arena serve`'s pages, API and Socket.IO (wss) over TLS in real Chromium; the
secure-context notice over plain http from a name that is not loopback, on every page.

Chromium trusts the test certificate by its public key alone
(`--ignore-certificate-errors-spki-list`): another certificate is refused, as a phone that
installed the CA refuses one it did not sign (the CA itself, names and chain, is checked by
Python's `ssl` against the same server).
"""

from __future__ import annotations

import asyncio
import base64
import hashlib
import json
import os
import ssl
import stat
import subprocess
import tempfile
import urllib.request
from pathlib import Path
from typing import Any

import aiohttp
import pytest
import socketio
from cryptography import x509
from cryptography.hazmat.primitives import serialization
from cryptography.hazmat.primitives.asymmetric import ec

from arena.cli.selfsigned import write_machine_certificate, write_self_signed
from arena.cli.serve import running_server
from arena.config import ConfigError, parse_config
from arena.http.addresses import lan_addresses
from arena.hub.engine import same_origin
from tests.browser import CHROMIUM_ARGS, chromium_path
from tests.http_kit import served_config
from tests.serve_kit import ARENA, REPO, Server, free_port, get_json

INSECURE = "Not a secure connection (plain http)"


def spki_pin(cert: Path) -> str:
    """The flag that makes Chromium accept `cert`'s public key (base64 SHA-256 of its
    SubjectPublicKeyInfo) and no other."""
    leaf = x509.load_pem_x509_certificates(cert.read_bytes())[0]
    spki = leaf.public_key().public_bytes(
        serialization.Encoding.DER, serialization.PublicFormat.SubjectPublicKeyInfo
    )
    digest = base64.b64encode(hashlib.sha256(spki).digest()).decode()
    return f"--ignore-certificate-errors-spki-list={digest}"


def _config(tmp_path: Path, **server: Any) -> Any:
    return parse_config({"server": server}, tmp_path / "arena.toml")


def test_tls_keys_are_checked_at_load_and_errors_name_the_key(tmp_path: Path) -> None:
    files = write_self_signed(tmp_path / "tls", ["localhost"], ["127.0.0.1"])
    other = write_self_signed(tmp_path / "other", ["localhost"], [])
    config = _config(tmp_path, tls_cert="tls/cert.pem", tls_key="tls/key.pem")
    assert config.server.tls_cert == files.cert and config.server.tls_key == files.key
    assert config.server.scheme == "https"
    assert _config(tmp_path).server.scheme == "http"
    cases = [
        ({"tls_cert": "tls/cert.pem"}, "arena.toml: server.tls_key: is needed too"),
        ({"tls_key": "tls/key.pem"}, "arena.toml: server.tls_cert: is needed too"),
        ({"tls_cert": "nope.pem", "tls_key": "tls/key.pem"}, "server.tls_cert: cannot read"),
        ({"tls_cert": "tls/cert.pem", "tls_key": "nope.pem"}, "server.tls_key: cannot read"),
        (
            {"tls_cert": "tls/cert.pem", "tls_key": "other/key.pem"},
            "server.tls_key: the key",
        ),
        ({"tls_cert": "arena.toml", "tls_key": "tls/key.pem"}, "server.tls_cert: "),
    ]
    (tmp_path / "arena.toml").write_text("[server]\n")
    for keys, expected in cases:
        with pytest.raises(ConfigError) as caught:
            _config(tmp_path, **keys)
        assert expected in str(caught.value), (keys, str(caught.value))
    assert "does not belong to the certificate" in _error(tmp_path, "tls/cert.pem", "other/key.pem")
    # A key with a passphrase is refused, never asked for on the terminal.
    key = serialization.load_pem_private_key(other.key.read_bytes(), None)
    encrypted = key.private_bytes(
        serialization.Encoding.PEM,
        serialization.PrivateFormat.PKCS8,
        serialization.BestAvailableEncryption(b"secret"),
    )
    (tmp_path / "locked.pem").write_bytes(encrypted)
    assert "passphrase" in _error(tmp_path, "other/cert.pem", "locked.pem")


def _error(tmp_path: Path, cert: str, key: str) -> str:
    with pytest.raises(ConfigError) as caught:
        _config(tmp_path, tls_cert=cert, tls_key=key)
    return str(caught.value)


def test_the_machine_certificate_names_this_machine_and_keeps_its_key_private(
    tmp_path: Path,
) -> None:
    files = write_machine_certificate(tmp_path / "tls")
    assert stat.S_IMODE(os.stat(files.key).st_mode) == 0o600
    leaf, ca = x509.load_pem_x509_certificates(files.cert.read_bytes())
    assert ca == x509.load_pem_x509_certificate(files.ca.read_bytes())
    names = leaf.extensions.get_extension_for_class(x509.SubjectAlternativeName).value
    dns = names.get_values_for_type(x509.DNSName)
    ips = {str(ip) for ip in names.get_values_for_type(x509.IPAddress)}
    assert "localhost" in dns and os.uname().nodename.lower() in dns
    assert {"127.0.0.1", "::1", *lan_addresses()} <= ips
    assert not leaf.extensions.get_extension_for_class(x509.BasicConstraints).value.ca
    assert ca.extensions.get_extension_for_class(x509.BasicConstraints).value.ca
    assert (leaf.not_valid_after_utc - leaf.not_valid_before_utc).days <= 398
    assert isinstance(leaf.public_key(), ec.EllipticCurvePublicKey)
    # The CA signed the leaf; its own key was never written anywhere.
    ca.public_key().verify(  # type: ignore[call-arg]
        leaf.signature, leaf.tbs_certificate_bytes, ec.ECDSA(leaf.signature_hash_algorithm)
    )
    assert sorted(p.name for p in files.cert.parent.iterdir()) == ["ca.pem", "cert.pem", "key.pem"]


@pytest.mark.browser
async def test_serve_answers_https_pages_api_and_socketio_over_wss(
    tmp_path: Path, pg_database: str
) -> None:
    files = write_machine_certificate(tmp_path / "tls")
    port = free_port()
    config = served_config(
        tmp_path, server={"port": port, "tls_cert": "tls/cert.pem", "tls_key": "tls/key.pem"},
        game={"bounds_m": {"x_min": -1.5, "y_min": -1.0, "x_max": 1.5, "y_max": 1.0}},
    )  # fmt: skip
    base = f"https://localhost:{port}"
    trusted = ssl.create_default_context(cafile=str(files.ca))
    async with running_server(config, pg_database):
        # The API over TLS, verified against the CA the phones install (name and chain).
        health = await asyncio.to_thread(_get_json, f"{base}/health", trusted)
        assert health["status"] in ("ok", "degraded")
        game = await asyncio.to_thread(_get_json, f"https://127.0.0.1:{port}/api/game", trusted)
        assert game["state"] == "lobby"
        # Plain http on the TLS port gets no page.
        with pytest.raises((ConnectionError, OSError)):
            await asyncio.to_thread(_get_json, f"http://127.0.0.1:{port}/api/game", None)
        # Socket.IO over wss, the certificate checked.
        http = aiohttp.ClientSession(connector=aiohttp.TCPConnector(ssl=trusted))
        client = socketio.AsyncClient(reconnection=False, http_session=http)
        boards: asyncio.Queue[Any] = asyncio.Queue()
        client.on("scores", boards.put_nowait, namespace="/kiosk")
        try:
            await client.connect(base, namespaces=["/kiosk"], transports=["websocket"])
            assert client.transport() == "websocket"
            assert "boards" in await asyncio.wait_for(boards.get(), 10)
        finally:
            await client.disconnect()
            await http.close()
        # Real Chromium: the home page and the kiosk (its /kiosk socket over wss), the
        # certificate's key trusted; with another key pinned, the same server is refused.
        pin = spki_pin(files.cert)
        await _in_chromium(base, [pin], secure=True, shot=tmp_path / "home.png")
        stranger = write_self_signed(tmp_path / "stranger", ["localhost"], ["127.0.0.1"])
        await _refused_in_chromium(base, [spki_pin(stranger.cert)])


async def _refused_in_chromium(base: str, args: list[str]) -> None:
    from playwright.async_api import Error as PlaywrightError
    from playwright.async_api import async_playwright

    async with async_playwright() as playwright:
        browser = await playwright.chromium.launch(
            executable_path=chromium_path(), headless=True, args=[*CHROMIUM_ARGS, *args]
        )
        try:
            page = await browser.new_page()
            with pytest.raises(PlaywrightError) as refused:
                await page.goto(f"{base}/")
            assert "ERR_CERT" in refused.value.message
        finally:
            await browser.close()


# The other pages: what each one's user loses over plain http, on the device it is made for.
ELSEWHERE = {
    "/highscores": ("the phones that join from this screen get plain http too", 1920, 1080),
    "/operator": ("the password and the session cookie cross the network unencrypted", 1440, 900),
    "/draw": ("the drawing link and the session cross the network unencrypted", 412, 860),
}


async def _insecure_elsewhere(page: Any, base: str, folder: Path) -> None:
    for path, (loss, width, height) in ELSEWHERE.items():
        await page.set_viewport_size({"width": width, "height": height})
        await page.goto(f"{base}{path}")
        line = page.locator("#insecure-context")
        await line.wait_for()
        text = await line.text_content() or ""
        assert text.startswith(f"{INSECURE}: {loss}") and "https" in text, (path, text)
        box = await line.bounding_box()
        assert box is not None and box["y"] >= 0 and box["y"] + box["height"] <= height, path
        scrolls = await page.evaluate("document.scrollingElement.scrollHeight > innerHeight")
        if path == "/highscores":  # a TV: the line fits on the screen with everything else
            assert not scrolls
        await page.screenshot(path=str(folder / f"insecure-{path.strip('/')}.png"))


def _get_json(url: str, context: ssl.SSLContext | None) -> Any:
    with urllib.request.urlopen(url, timeout=10, context=context) as response:
        return json.loads(response.read())


async def _in_chromium(base: str, args: list[str], *, secure: bool, shot: Path) -> None:
    from playwright.async_api import async_playwright

    async with async_playwright() as playwright:
        browser = await playwright.chromium.launch(
            executable_path=chromium_path(), headless=True, args=[*CHROMIUM_ARGS, *args]
        )
        try:
            context = await browser.new_context(viewport={"width": 412, "height": 860})
            page = await context.new_page()
            errors: list[str] = []
            page.on("pageerror", lambda exc: errors.append(str(exc)))
            await page.goto(f"{base}/")
            await page.wait_for_selector("body[data-ready='true']")
            facts = await page.evaluate(
                "({secure: window.isSecureContext, isolated: window.crossOriginIsolated,"
                " decoder: typeof ImageDecoder, gamepads: typeof navigator.getGamepads,"
                " protocol: location.protocol})"
            )
            notice = page.locator("#insecure-context")
            if secure:
                assert facts == {"secure": True, "isolated": True, "decoder": "function",
                                 "gamepads": "function", "protocol": "https:"}  # fmt: skip
                assert await notice.count() == 0
                await page.goto(f"{base}/highscores")
                await page.wait_for_selector("#link[data-state='connected']", state="attached")
                assert await page.evaluate("document.body.dataset.pushes") == "1"
            else:
                assert facts["secure"] is False and facts["isolated"] is False
                assert facts["decoder"] == "undefined" and facts["protocol"] == "http:"
                assert await notice.is_visible()
                assert (await notice.text_content() or "").startswith(INSECURE)
                await page.screenshot(path=str(shot))
                await page.goto(f"{base}/play")  # the player view: over it, not in its flow
                overlay = page.locator("#insecure-context")
                await overlay.wait_for()
                assert await overlay.evaluate("e => getComputedStyle(e).position") == "fixed"
                await _insecure_elsewhere(page, base, shot.parent)
            assert errors == []
        finally:
            await browser.close()


@pytest.mark.browser
async def test_plain_http_from_a_lan_name_shows_what_the_player_loses(
    tmp_path: Path, pg_database: str
) -> None:
    # A name that is not "potentially trustworthy" to Chromium (localhost and 127.0.0.1 are):
    # arena.test, resolved by Chromium itself to another loopback address.
    port = free_port()
    config = served_config(
        tmp_path, server={"host": "127.0.0.2", "port": port, "allowed_hosts": ["arena.test"]},
        game={"bounds_m": {"x_min": -1.5, "y_min": -1.0, "x_max": 1.5, "y_max": 1.0}},
    )  # fmt: skip
    rules = ["--host-resolver-rules=MAP arena.test 127.0.0.2", "--disable-features=HttpsUpgrades"]
    async with running_server(config, pg_database):
        shot = tmp_path / "home-insecure.png"
        await _in_chromium(f"http://arena.test:{port}", rules, secure=False, shot=shot)


def test_socketio_takes_the_origin_of_the_scheme_the_request_came_over() -> None:
    environ = {"HTTP_HOST": "arena.local:8443", "wsgi.url_scheme": "http"}
    assert same_origin("http://arena.local:8443", environ)
    assert not same_origin("https://arena.local:8443", environ)
    assert not same_origin("http://evil.example", environ)
    assert not same_origin(None, environ)


@pytest.mark.slow
def test_init_tls_then_serve_answers_https(monkeypatch: pytest.MonkeyPatch) -> None:
    with tempfile.TemporaryDirectory(prefix="arena-tls-") as folder:
        os.chmod(folder, 0o755)  # the embedded PostgreSQL's user walks into it
        site = Path(folder) / "site"
        port = free_port()
        camera = f"http://127.0.0.2:{free_port()}/video"  # not there yet: a status
        made = subprocess.run(
            [*ARENA, "init", str(site), "--tls", "--port", str(port), "--camera", camera],
            capture_output=True, text=True, timeout=120, cwd=REPO, check=False,
        )  # fmt: skip
        assert made.returncode == 0, made.stderr
        assert "tls/ca.pem" in made.stdout
        # urllib's default context trusts the CA arena init made, and only it.
        monkeypatch.setenv("SSL_CERT_FILE", str(site / "tls" / "ca.pem"))
        server = Server(site / "arena.toml", site / "data")
        server.args = ["serve", "--config", str(site / "arena.toml")]
        server.port, server.url = port, f"https://localhost:{port}"
        health = server.start()
        try:
            assert health["database"] == "ok"
            assert get_json(f"{server.url}/api/game")["state"] == "lobby"
            assert "serving on https://0.0.0.0:" in server.log
        finally:
            code, log = server.stop()
        assert code == 0, log
