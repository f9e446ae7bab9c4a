"""The URL phones join at, from how the server listens and how the page was asked for."""

from __future__ import annotations

import ipaddress

from arena.http.addresses import is_loopback, join_url, lan_addresses, machine_names

LAN = ["192.168.1.20", "fd00::2"]


def test_a_page_asked_for_over_the_lan_gives_that_address() -> None:
    assert (
        join_url("http", "0.0.0.0", 8080, "192.168.1.20:8080", LAN) == "http://192.168.1.20:8080/"
    )
    assert join_url("https", "::", 8443, "arena.local:8443", LAN) == "https://arena.local:8443/"
    assert join_url("https", "::", 443, "[fd00::2]", LAN) == "https://[fd00::2]/"


def test_a_page_opened_on_the_server_itself_gives_a_lan_address_not_loopback() -> None:
    assert join_url("http", "0.0.0.0", 8080, "127.0.0.1:8080", LAN) == "http://192.168.1.20:8080/"
    assert join_url("https", "", 443, "localhost", LAN) == "https://192.168.1.20/"
    assert join_url("http", "10.0.0.7", 8080, "localhost:8080", LAN) == "http://10.0.0.7:8080/"
    assert join_url("http", "fd00::2", 80, "[::1]", LAN) == "http://[fd00::2]/"


def test_a_server_on_loopback_only_has_nothing_better_than_the_host_it_was_asked_with() -> None:
    assert join_url("http", "127.0.0.1", 8080, "127.0.0.1:8080", LAN) == "http://127.0.0.1:8080/"
    assert join_url("http", "0.0.0.0", 8080, "localhost:8080", []) == "http://localhost:8080/"


def test_loopback_names_and_addresses() -> None:
    assert all(is_loopback(h) for h in ("localhost", "127.0.0.2", "::1", "[::1]", "LOCALHOST"))
    assert not any(is_loopback(h) for h in ("192.168.1.2", "arena.local", "fd00::2"))


def test_this_machines_names_and_addresses() -> None:
    names = machine_names()
    assert "localhost" in names and names[0] != "localhost"
    for address in lan_addresses():
        ip = ipaddress.ip_address(address)
        assert not (ip.is_loopback or ip.is_link_local)
