"""This machine's names and addresses, and the URL a phone on the LAN joins at."""

from __future__ import annotations

import ipaddress
import socket
from collections.abc import Sequence

import ifaddr

from arena.http.guard import host_name

LOOPBACK_NAMES = frozenset({"localhost", "localhost.localdomain", "ip6-localhost"})
WILDCARDS = frozenset({"", "0.0.0.0", "::"})


def lan_addresses() -> list[str]:
    """The host's addresses other phones could reach: not loopback, not link-local; IPv4 first."""
    found: list[ipaddress.IPv4Address | ipaddress.IPv6Address] = []
    for adapter in ifaddr.get_adapters():
        for ip in adapter.ips:
            raw = ip.ip if isinstance(ip.ip, str) else ip.ip[0]
            try:
                address = ipaddress.ip_address(raw.split("%")[0])
            except ValueError:
                continue
            if address.is_loopback or address.is_link_local or address.is_multicast:
                continue
            if address not in found:
                found.append(address)
    found.sort(key=lambda a: (a.version, not a.is_private))
    return [str(a) for a in found]


def machine_names() -> list[str]:
    """The DNS names this machine answers to here: its host name (and its .local), localhost."""
    host = socket.gethostname().strip().lower()
    names = [host, f"{host}.local"] if host and "." not in host else [host]
    return [n for n in dict.fromkeys([*names, "localhost"]) if n]


def is_loopback(host: str) -> bool:
    """Whether `host` (a name or an address, IPv6 with or without brackets) is this machine only."""
    host = host.strip("[]").lower()
    if host in LOOPBACK_NAMES:
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


def _url_host(host: str) -> str:
    """A host as a URL writes it: an IPv6 address in brackets."""
    try:
        return f"[{host}]" if ipaddress.ip_address(host).version == 6 else host
    except ValueError:
        return host


def join_url(
    scheme: str, listen_host: str, port: int, request_host: str, lan: Sequence[str]
) -> str:
    """The URL phones join at, for a page asked for with the Host header `request_host`.

    A Host the request came to from the network is reachable: it is the answer. A page opened
    on this machine itself (localhost) shows the address the server listens on, or when it
    listens on every address the first LAN address; a server on loopback only has nothing
    better than the Host it was asked with.
    """
    default_port = {"http": 80, "https": 443}.get(scheme)
    suffix = "" if port == default_port else f":{port}"
    if request_host and not is_loopback(host_name(request_host)):
        return f"{scheme}://{request_host}/"
    if listen_host not in WILDCARDS and not is_loopback(listen_host):
        return f"{scheme}://{_url_host(listen_host)}{suffix}/"
    if listen_host in WILDCARDS and lan:
        return f"{scheme}://{_url_host(lan[0])}{suffix}/"
    return f"{scheme}://{request_host or _url_host(listen_host or 'localhost')}/"
