"""OPC UA security for the served axis: certificates, users, Basic256Sha256.

With security on, the server offers only Basic256Sha256 in Sign and SignAndEncrypt mode,
accepts only the client certificates in its ``trusted`` folder, and only user name and
password tokens of the users file; anonymous access is refused. A session on a channel
without security is refused too, whatever its password (asyncua's server would let one
activate).

- :func:`make_certificates` writes a folder: the server's self-signed certificate and key,
  a client's, and ``trusted/`` holding the client's certificate (``smismo serve
  --make-certificate DIR``).
- The users file is TOML, ``[users]`` with one ``name = "pbkdf2-sha256$..."`` per user
  (:func:`hash_password`, ``smismo serve --hash-password``); no password is stored.
"""

from __future__ import annotations

import hashlib
import hmac
import os
import secrets
import shutil
import socket
import tempfile
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from smismo.errors import ConfigError

__all__ = [
    "CLIENT_URI",
    "SERVER_URI",
    "Security",
    "hash_password",
    "load_users",
    "make_certificates",
]

SERVER_URI = "urn:smismo:axis:server"
CLIENT_URI = "urn:smismo:axis:client"
"""The application URIs of the certificates :func:`make_certificates` writes (a client
that uses its certificate must give this URI)."""
SERVER_FILES = ("server_cert.der", "server_key.pem")
CLIENT_FILES = ("client_cert.der", "client_key.pem")
_ITERATIONS = 200_000
_SCHEME = "pbkdf2-sha256"


def hash_password(password: str, *, iterations: int = _ITERATIONS) -> str:
    """The users file's entry for ``password``: ``pbkdf2-sha256$N$salt$hash`` (hex)."""
    salt = secrets.token_bytes(16)
    digest = hashlib.pbkdf2_hmac("sha256", password.encode(), salt, iterations)
    return f"{_SCHEME}${iterations}${salt.hex()}${digest.hex()}"


def _verified(password: str, entry: str) -> bool:
    scheme, iterations, salt, digest = entry.split("$")
    computed = hashlib.pbkdf2_hmac("sha256", password.encode(), bytes.fromhex(salt),
                                   int(iterations))  # fmt: skip
    return scheme == _SCHEME and hmac.compare_digest(computed.hex(), digest)


def load_users(path: str | os.PathLike[str]) -> dict[str, str]:
    """The users of a users file, each with its password's entry.

    Raises
    ------
    ConfigError
        If the file cannot be read, is not TOML, has no ``[users]`` or an entry that is
        not of :func:`hash_password`'s form.
    """
    source = Path(path)
    try:
        document = tomllib.loads(source.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError) as error:
        raise ConfigError(f"{source}: cannot read the users file ({error})") from None
    except tomllib.TOMLDecodeError as error:
        raise ConfigError(f"{source}: not TOML ({error})") from None
    users = document.get("users")
    if not isinstance(users, dict) or not users:
        raise ConfigError(f"{source}: no [users] table with at least one user")
    for name, entry in users.items():
        parts = entry.split("$") if isinstance(entry, str) else []
        if len(parts) != 4 or parts[0] != _SCHEME or not parts[1].isdigit():
            raise ConfigError(
                f"{source}: users.{name} is not a password entry: allowed "
                f'"{_SCHEME}$ITERATIONS$SALT$HASH" (smismo serve --hash-password writes one)'
            )
        try:
            bytes.fromhex(parts[2]), bytes.fromhex(parts[3])
        except ValueError:
            raise ConfigError(f"{source}: users.{name}: its salt and hash are not hex") from None
    return {str(name): str(entry) for name, entry in users.items()}


def make_certificates(folder: str | os.PathLike[str], host: str | None = None) -> list[Path]:
    """Write a server's and a client's self-signed certificates and keys into ``folder``.

    The folder gets ``server_cert.der``, ``server_key.pem``, ``client_cert.der``,
    ``client_key.pem`` and ``trusted/client_cert.der`` (the server trusts that client).
    It is written whole or not at all (built beside it, then renamed).

    Raises
    ------
    ConfigError
        If ``folder`` exists.
    """
    import asyncio

    from asyncua.crypto.cert_gen import setup_self_signed_certificate
    from cryptography.x509.oid import ExtendedKeyUsageOID

    target = Path(folder)
    if target.exists():
        raise ConfigError(f"{target} exists: give a new folder for the certificates")
    name = host or socket.gethostname()
    staging = Path(tempfile.mkdtemp(prefix=f".{target.name}.", dir=target.parent or Path(".")))
    try:

        async def write() -> None:
            for (cert, key), uri, use in (
                (SERVER_FILES, SERVER_URI, ExtendedKeyUsageOID.SERVER_AUTH),
                (CLIENT_FILES, CLIENT_URI, ExtendedKeyUsageOID.CLIENT_AUTH),
            ):
                await setup_self_signed_certificate(
                    staging / key, staging / cert, uri, name, [use],
                    {"commonName": f"smismo axis {uri.rsplit(':', 1)[1]}"},
                )  # fmt: skip

        asyncio.run(write())
        (staging / "trusted").mkdir()
        shutil.copyfile(staging / CLIENT_FILES[0], staging / "trusted" / CLIENT_FILES[0])
        staging.rename(target)
    finally:
        shutil.rmtree(staging, ignore_errors=True)
    return sorted(p for p in target.rglob("*") if p.is_file())


@dataclass(frozen=True, slots=True)
class Security:
    """The served axis' OPC UA security: its certificate folder and its users.

    Attributes
    ----------
    folder : Path
        Holds ``server_cert.der``, ``server_key.pem`` and ``trusted/`` (the clients'
        certificates the server accepts, DER), as :func:`make_certificates` writes it.
    users : dict of str to str
        Each user's password entry (:func:`load_users`).
    """

    folder: Path
    users: dict[str, str]

    def check(self) -> None:
        """Raise :class:`~smismo.errors.ConfigError` if a file the server needs is missing."""
        for name in (*SERVER_FILES, "trusted"):
            if not (self.folder / name).exists():
                raise ConfigError(
                    f"{self.folder}: no {name} (smismo serve --make-certificate DIR writes it)"
                )

    def trusted(self) -> set[bytes]:
        """The DER certificates of ``trusted/``: the clients the server accepts."""
        return {p.read_bytes() for p in (self.folder / "trusted").iterdir() if p.is_file()}

    def user_manager(self) -> Any:
        """asyncua's user manager: a user of the file, on a trusted client's channel only."""
        from asyncua.crypto.permission_rules import User, UserRole

        users = self.users
        trusted = self.trusted()

        class Users:
            def get_user(
                self, iserver: Any, username: str | None = None, password: str | None = None,
                certificate: Any = None,
            ) -> User | None:  # fmt: skip
                del iserver
                # the secure channel's own client certificate (none: a channel without
                # security), checked here too, as a client need not repeat it in its
                # CreateSession, where asyncua checks it
                if not certificate or bytes(certificate) not in trusted:
                    return None
                if username not in users or password is None:
                    return None
                return User(role=UserRole.User, name=username) if _verified(
                    password, users[username]) else None  # fmt: skip

        return Users()

    async def configure(self, server: Any) -> None:
        """Give ``server`` (asyncua's) the policies, certificate, validator and tokens."""
        from asyncua import ua
        from asyncua.crypto.truststore import TrustStore
        from asyncua.crypto.validator import CertificateValidator, CertificateValidatorOptions

        server.set_security_policy([ua.SecurityPolicyType.Basic256Sha256_SignAndEncrypt,
                                    ua.SecurityPolicyType.Basic256Sha256_Sign])  # fmt: skip
        server.set_identity_tokens([ua.UserNameIdentityToken])
        await server.set_application_uri(SERVER_URI)
        await server.load_certificate(str(self.folder / SERVER_FILES[0]))
        await server.load_private_key(str(self.folder / SERVER_FILES[1]))
        trust = TrustStore([self.folder / "trusted"], [])
        await trust.load()
        options = CertificateValidatorOptions.TRUSTED_VALIDATION
        options |= CertificateValidatorOptions.PEER_CLIENT
        server.set_certificate_validator(CertificateValidator(options, trust))
