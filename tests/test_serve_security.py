"""OPC UA security of the served axis: certificates, users, and what is refused."""

from __future__ import annotations

import asyncio
import contextlib
import dataclasses
from collections.abc import Awaitable, Callable, Iterator
from pathlib import Path
from typing import Any

import pytest

pytest.importorskip("asyncua")
from asyncua import ua
from asyncua.client.client import Client
from asyncua.crypto.security_policies import SecurityPolicyBasic256Sha256
from asyncua.ua.uaerrors import UaError, UaStatusCodeError

from ports import free_port
from smismo.cli import main
from smismo.errors import ConfigError
from smismo.params import OperatingCondition, SystemParameters
from smismo.scenario import preset
from smismo.serve import ServedRun
from smismo.serve.opcua import NAMESPACE, OpcUaAxis
from smismo.serve.security import (
    CLIENT_URI,
    Security,
    hash_password,
    load_users,
    make_certificates,
)

SCENARIO = dataclasses.replace(preset("thesis-horizontal"), duration=0.5, metrics_step=None)


@pytest.fixture(scope="module")
def folders(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    root = tmp_path_factory.mktemp("pki")
    make_certificates(root / "axis", host="localhost")
    make_certificates(root / "rogue", host="localhost")  # a client the server does not trust
    return root / "axis", root / "rogue"


def test_the_certificate_folder_is_whole_and_never_overwritten(folders: tuple[Path, Path]) -> None:
    axis, _ = folders
    names = sorted(str(p.relative_to(axis)) for p in axis.rglob("*") if p.is_file())
    assert names == ["client_cert.der", "client_key.pem", "server_cert.der", "server_key.pem",
                     "trusted/client_cert.der"]  # fmt: skip
    with pytest.raises(ConfigError, match="exists"):
        make_certificates(axis)


def test_a_users_file_holds_hashes_that_check_passwords(tmp_path: Path) -> None:
    entry = hash_password("s3cret", iterations=1000)
    assert "s3cret" not in entry
    path = tmp_path / "users.toml"
    path.write_text(f'[users]\noperator = "{entry}"\n')
    assert load_users(path) == {"operator": entry}
    path.write_text('[users]\noperator = "s3cret"\n')
    with pytest.raises(ConfigError, match="not a password entry"):
        load_users(path)


async def _client(url: str, folder: Path, user: str | None, password: str | None,
                  secure: bool = True) -> Client:  # fmt: skip
    client = Client(url, timeout=10)
    if secure:
        client.application_uri = CLIENT_URI
        await client.set_security(
            SecurityPolicyBasic256Sha256, certificate=str(folder / "client_cert.der"),
            private_key=str(folder / "client_key.pem"),
            mode=ua.MessageSecurityMode.SignAndEncrypt,
        )  # fmt: skip
    if user is not None:
        client.set_user(user)
    if password is not None:
        client.set_password(password)
    return client


def _secure_server(folder: Path, body: Callable[[str], Awaitable[None]]) -> None:
    users = {"operator": hash_password("s3cret", iterations=1000)}
    security = Security(folder, users)
    run = ServedRun(SystemParameters(), SCENARIO, OperatingCondition(), stepped=True,
                    watchdog=0.0)  # fmt: skip
    url = f"opc.tcp://127.0.0.1:{free_port()}/smismo"

    async def serve() -> None:
        front = OpcUaAxis(run.exchange, url, configure=security.configure,
                          user_manager=security.user_manager(), clock=False)  # fmt: skip
        run.start()
        await front.start()
        try:
            await asyncio.wait_for(body(url), 120.0)
        finally:
            run.stop()
            await front.stop()

    asyncio.run(serve())


def test_only_a_trusted_client_with_a_password_gets_in(folders: tuple[Path, Path]) -> None:
    axis_folder, rogue = folders
    outcomes: dict[str, str] = {}

    async def attempt(label: str, client: Client) -> None:
        try:
            await client.connect()
        except (UaError, UaStatusCodeError, OSError, TimeoutError) as error:
            code = getattr(error, "code", None)
            outcomes[label] = ua.StatusCode(code).name if code else type(error).__name__
            return
        try:
            index = await client.get_namespace_index(NAMESPACE)
            x_vp = await client.nodes.objects.get_child([f"{index}:Axis", f"{index}:x_vp"])
            await x_vp.write_value(ua.Variant(0.1, ua.VariantType.Double))
            outcomes[label] = "wrote"
        finally:
            await client.disconnect()

    async def clients(url: str) -> None:
        await attempt("right password", await _client(url, axis_folder, "operator", "s3cret"))
        await attempt("wrong password", await _client(url, axis_folder, "operator", "guess"))
        await attempt("anonymous", await _client(url, axis_folder, None, None))
        await attempt("untrusted", await _client(url, rogue, "operator", "s3cret"))
        await attempt("no security", await _client(url, axis_folder, "operator", "s3cret",
                                                    secure=False))  # fmt: skip
        with _ignoring_endpoints():
            await attempt("no security, forced", _forced_none(url))
        await attempt("untrusted, certificate left out", _without_certificate(
            await _client(url, rogue, "operator", "s3cret")))  # fmt: skip

    _secure_server(axis_folder, clients)
    assert outcomes["right password"] == "wrote"
    assert outcomes["wrong password"] == "BadUserAccessDenied"
    assert outcomes["anonymous"] == "BadIdentityTokenRejected"
    assert outcomes["untrusted"] == "BadCertificateUntrusted"
    assert outcomes["no security"] == "UaError"  # the server offers no endpoint without it
    assert outcomes["untrusted, certificate left out"] == "BadUserAccessDenied"
    forced = outcomes["no security, forced"]
    assert forced in ("BadUserAccessDenied", "BadIdentityTokenInvalid"), forced


def _forced_none(url: str) -> Any:
    """A client that ignores the endpoints and logs in with the right password, unsecured."""
    client = Client(url, timeout=10)
    client.set_user("operator")
    client.set_password("s3cret")
    return client


def _without_certificate(client: Client) -> Client:
    """A client on a secure channel that leaves its certificate out of CreateSession, where
    asyncua's server would check it against the trusted ones."""
    sent = client.uaclient.create_session

    async def create_session(params: ua.CreateSessionParameters) -> Any:
        params.ClientCertificate = None
        return await sent(params)

    client.uaclient.create_session = create_session  # type: ignore[method-assign,assignment]
    return client


@contextlib.contextmanager
def _ignoring_endpoints() -> Iterator[None]:
    """Clients pick an unsecured user token whatever the server offers (an attacker's)."""
    found = Client.find_endpoint

    def none_endpoint(endpoints: list[Any], mode: Any, policy: str) -> Any:
        chosen = found(endpoints, ua.MessageSecurityMode.SignAndEncrypt,
                       endpoints[0].SecurityPolicyUri)  # fmt: skip
        chosen.UserIdentityTokens[0].SecurityPolicyUri = ua.SecurityPolicyType.NoSecurity.value
        return chosen

    Client.find_endpoint = staticmethod(none_endpoint)  # type: ignore[method-assign,assignment]
    try:
        yield
    finally:
        Client.find_endpoint = staticmethod(found)  # type: ignore[method-assign]


def test_bad_security_flags_exit_2(tmp_path: Path, folders: tuple[Path, Path]) -> None:
    axis_folder, _ = folders
    users = tmp_path / "users.toml"
    users.write_text('[users]\noperator = "plain"\n')
    assert main(["serve", "--stepped", "--certificates", str(axis_folder)]) == 2
    assert main(["serve", "--stepped", "--certificates", str(axis_folder), "--users",
                 str(users)]) == 2  # fmt: skip
    assert main(["serve", "--stepped", "--certificates", str(tmp_path), "--users",
                 str(users)]) == 2  # fmt: skip
    assert main(["serve", "--make-certificate", str(axis_folder)]) == 2
