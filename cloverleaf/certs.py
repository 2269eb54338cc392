"""`cloverleaf certs DIR --agents uav1,uav2`: a test CA and one certificate per process.

Every certificate's common name is the process's name (the agent's vehicle id, `sim`,
`router`), which is what the access-control rules match: a process may publish only on
its own keys. Keys are ECDSA P-256; certificates are valid for both TLS server and client
use (every Zenoh process may accept and initiate links). For test missions, not for a CA
you would keep.
"""

from __future__ import annotations

import datetime as dt
import ipaddress
import json
from pathlib import Path

from cloverleaf.kernel.extras import missing_extra

try:
    from cryptography import x509
except ImportError as exc:
    raise missing_extra("cryptography", "cloverleaf certs (TLS)") from exc
from cryptography.hazmat.primitives import hashes, serialization
from cryptography.hazmat.primitives.asymmetric import ec
from cryptography.x509.oid import ExtendedKeyUsageOID, NameOID


def _name(cn: str) -> x509.Name:
    return x509.Name([x509.NameAttribute(NameOID.COMMON_NAME, cn), x509.NameAttribute(NameOID.ORGANIZATION_NAME,
                                                                                      "cloverleaf test mission")])


def _write_key(key: ec.EllipticCurvePrivateKey, path: Path) -> None:
    path.write_bytes(key.private_bytes(serialization.Encoding.PEM, serialization.PrivateFormat.PKCS8,
                                       serialization.NoEncryption()))
    path.chmod(0o600)


def make_ca(out: Path, cn: str = "cloverleaf-test-ca") -> tuple[x509.Certificate, ec.EllipticCurvePrivateKey]:
    key = ec.generate_private_key(ec.SECP256R1())
    now = dt.datetime.now(dt.UTC)
    cert = (x509.CertificateBuilder().subject_name(_name(cn)).issuer_name(_name(cn)).public_key(key.public_key())
            .serial_number(x509.random_serial_number()).not_valid_before(now - dt.timedelta(minutes=5))
            .not_valid_after(now + dt.timedelta(days=365))
            .add_extension(x509.BasicConstraints(ca=True, path_length=0), critical=True)
            .add_extension(x509.KeyUsage(digital_signature=True, key_cert_sign=True, crl_sign=True,
                                         content_commitment=False, key_encipherment=False, data_encipherment=False,
                                         key_agreement=False, encipher_only=False, decipher_only=False), critical=True)
            .sign(key, hashes.SHA256()))
    out.mkdir(parents=True, exist_ok=True)
    (out / "ca.pem").write_bytes(cert.public_bytes(serialization.Encoding.PEM))
    _write_key(key, out / "ca-key.pem")
    return cert, key


def make_cert(out: Path, cn: str, ca: x509.Certificate, ca_key: ec.EllipticCurvePrivateKey,
              hosts: tuple[str, ...] = ("localhost", "127.0.0.1")) -> None:
    key = ec.generate_private_key(ec.SECP256R1())
    now = dt.datetime.now(dt.UTC)
    sans: list[x509.GeneralName] = []
    for h in hosts:
        try:
            sans.append(x509.IPAddress(ipaddress.ip_address(h)))
        except ValueError:
            sans.append(x509.DNSName(h))
    cert = (x509.CertificateBuilder().subject_name(_name(cn)).issuer_name(ca.subject).public_key(key.public_key())
            .serial_number(x509.random_serial_number()).not_valid_before(now - dt.timedelta(minutes=5))
            .not_valid_after(now + dt.timedelta(days=90))
            .add_extension(x509.SubjectAlternativeName(sans), critical=False)
            .add_extension(x509.ExtendedKeyUsage([ExtendedKeyUsageOID.SERVER_AUTH, ExtendedKeyUsageOID.CLIENT_AUTH]),
                           critical=False)
            .add_extension(x509.BasicConstraints(ca=False, path_length=None), critical=True)
            .sign(ca_key, hashes.SHA256()))
    (out / f"{cn}.pem").write_bytes(cert.public_bytes(serialization.Encoding.PEM))
    _write_key(key, out / f"{cn}-key.pem")


def make_mission_certs(out_dir: str | Path, names: list[str],
                       hosts: tuple[str, ...] = ("localhost", "127.0.0.1")) -> Path:
    out = Path(out_dir)
    ca, ca_key = make_ca(out)
    for cn in names:
        make_cert(out, cn, ca, ca_key, hosts)
    (out / "names.json").write_text(json.dumps(names) + "\n")
    return out
