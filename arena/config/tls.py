"""HTTPS for `arena serve`: the server's TLS context from `server.tls_cert` and `server.tls_key`.

A phone on the LAN reaching `http://192.168.x.x` is not a secure context: the browser withholds
cross-origin isolation, WebCodecs' ImageDecoder and the Gamepad API from the player page. With a
certificate and key the same port serves the pages, the API and Socket.IO (wss) over TLS.
"""

from __future__ import annotations

import ssl
from dataclasses import dataclass
from pathlib import Path

CERT_FILE, KEY_FILE, CA_FILE = "cert.pem", "key.pem", "ca.pem"


@dataclass(frozen=True)
class TlsFiles:
    """A certificate chain (leaf, then its CA), its key, and the CA alone (for phones)."""

    cert: Path
    key: Path
    ca: Path

    @classmethod
    def in_folder(cls, folder: Path) -> TlsFiles:
        """The files as `arena init --tls` lays them out in `folder` (DIR/tls)."""
        return cls(folder / CERT_FILE, folder / KEY_FILE, folder / CA_FILE)


class TlsError(ValueError):
    """The certificate or key cannot be used; the message says why, `which` names the file at
    fault ("certificate" or "key")."""

    def __init__(self, message: str, which: str = "key") -> None:
        """An error about the certificate or (the default) the key."""
        super().__init__(message)
        self.which = which


def _never_prompt() -> bytes:
    """The password callback: an encrypted key is refused instead of asked for on a terminal."""
    raise TlsError("the key is encrypted with a passphrase (use an unencrypted key, mode 0600)")


def server_context(cert: Path, key: Path) -> ssl.SSLContext:
    """A TLS 1.2+ server context holding `cert` (PEM, the chain after the leaf) and `key`."""
    for what, path in (("certificate", cert), ("key", key)):
        try:
            with path.open("rb") as handle:
                handle.read(1)
        except OSError as err:
            reason = err.strerror or str(err)
            raise TlsError(f"cannot read the {what} {path}: {reason}", what) from None
    context = ssl.SSLContext(ssl.PROTOCOL_TLS_SERVER)
    context.minimum_version = ssl.TLSVersion.TLSv1_2
    try:
        context.load_cert_chain(cert, key, password=_never_prompt)
    except TlsError:
        raise
    except ssl.SSLError as err:
        reason = (err.reason or str(err)).lower().replace("_", " ")
        if "mismatch" in reason:
            raise TlsError(f"the key {key} does not belong to the certificate {cert}") from None
        # OpenSSL reads the certificate first: a PEM failure before the key names the certificate.
        which = "key" if "key" in reason or "bad decrypt" in reason else "certificate"
        raise TlsError(
            f"{cert} and {key} are not a PEM certificate and key ({reason})", which
        ) from None
    return context
