"""`arena init --tls`: a certificate for this machine's names and addresses, signed by a CA made
for it alone, whose private key is thrown away once it has signed.

Phones trust the server by installing `ca.pem` once (Android: Settings > Security > Install a
certificate > CA certificate; iOS: open it, then trust it under Certificate Trust Settings);
until then the browser warns once and the player can go on. As the CA's key exists nowhere, the
CA a phone trusts can never vouch for any other site.
"""

from __future__ import annotations

import datetime
import ipaddress
from collections.abc import Sequence
from pathlib import Path

from cryptography import x509
from cryptography.hazmat.primitives import hashes, serialization
from cryptography.hazmat.primitives.asymmetric import ec
from cryptography.x509.oid import ExtendedKeyUsageOID, NameOID

from arena.cli.private import write_private
from arena.config.tls import TlsFiles

# Browsers refuse server certificates valid for longer than 398 days.
VALID_DAYS = 397
# The CA signs certificates (one) and nothing else.
CA_KEY_USAGE = x509.KeyUsage(
    digital_signature=False, content_commitment=False, key_encipherment=False,
    data_encipherment=False, key_agreement=False, key_cert_sign=True, crl_sign=True,
    encipher_only=False, decipher_only=False,
)  # fmt: skip


def _name(common_name: str) -> x509.Name:
    return x509.Name(
        [
            x509.NameAttribute(NameOID.ORGANIZATION_NAME, "Arena"),
            x509.NameAttribute(NameOID.COMMON_NAME, common_name),
        ]
    )


def write_self_signed(
    tls_dir: Path,
    names: Sequence[str],
    addresses: Sequence[str],
    now: datetime.datetime | None = None,
) -> TlsFiles:
    """Write `tls_dir`/cert.pem, key.pem (0600) and ca.pem for `names` and `addresses`."""
    if not names and not addresses:
        raise ValueError("a certificate needs at least one name or address")
    now = now or datetime.datetime.now(datetime.UTC)
    start, end = now - datetime.timedelta(hours=1), now + datetime.timedelta(days=VALID_DAYS)
    ca_key = ec.generate_private_key(ec.SECP256R1())
    host = names[0] if names else addresses[0]
    ca_name = _name(f"Arena on {host} (local CA)")
    ca = (
        x509.CertificateBuilder()
        .subject_name(ca_name)
        .issuer_name(ca_name)
        .public_key(ca_key.public_key())
        .serial_number(x509.random_serial_number())
        .not_valid_before(start)
        .not_valid_after(end)
        .add_extension(x509.BasicConstraints(ca=True, path_length=0), critical=True)
        .add_extension(CA_KEY_USAGE, critical=True)
        .add_extension(x509.SubjectKeyIdentifier.from_public_key(ca_key.public_key()), False)
        .sign(ca_key, hashes.SHA256())
    )
    key = ec.generate_private_key(ec.SECP256R1())
    alt_names: list[x509.GeneralName] = [x509.DNSName(n) for n in dict.fromkeys(names)]
    alt_names += [x509.IPAddress(ipaddress.ip_address(a)) for a in dict.fromkeys(addresses)]
    leaf = (
        x509.CertificateBuilder()
        .subject_name(_name(host))
        .issuer_name(ca_name)
        .public_key(key.public_key())
        .serial_number(x509.random_serial_number())
        .not_valid_before(start)
        .not_valid_after(end)
        .add_extension(x509.SubjectAlternativeName(alt_names), critical=False)
        .add_extension(x509.BasicConstraints(ca=False, path_length=None), critical=True)
        .add_extension(x509.ExtendedKeyUsage([ExtendedKeyUsageOID.SERVER_AUTH]), critical=False)
        .add_extension(
            x509.AuthorityKeyIdentifier.from_issuer_public_key(ca_key.public_key()), False
        )
        .sign(ca_key, hashes.SHA256())
    )
    tls_dir.mkdir(parents=True, exist_ok=True)
    files = TlsFiles.in_folder(tls_dir)
    pem = serialization.Encoding.PEM
    write_private(
        files.key,
        key.private_bytes(pem, serialization.PrivateFormat.PKCS8, serialization.NoEncryption()),
    )
    files.cert.write_bytes(leaf.public_bytes(pem) + ca.public_bytes(pem))
    files.ca.write_bytes(ca.public_bytes(pem))
    return files


def write_machine_certificate(tls_dir: Path) -> TlsFiles:
    """The certificate for this machine as phones on the LAN reach it: its host name (and
    .local), localhost, 127.0.0.1, ::1 and every LAN address it has now."""
    from arena.http.addresses import lan_addresses, machine_names

    return write_self_signed(tls_dir, machine_names(), ["127.0.0.1", "::1", *lan_addresses()])
