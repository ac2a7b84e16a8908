"""--secure's configuration: credential files, their modes, and the ACL that zenoh is given."""

from __future__ import annotations

import json
import os
import stat
from pathlib import Path

import pytest

from protocol import keys
from protocol.bus import BusError, ZenohBus, zenoh_config
from protocol.secure import (
    CREDENTIALS_ENV,
    LAUNCHER,
    Credentials,
    CredentialsError,
    SecureRun,
)

COMPONENTS = ["sim", "reactive", "radic", "planner", "viewer"]


def make(tmp_path: Path, **kw: object) -> SecureRun:
    args: dict[str, object] = {
        "robot": "r1",
        "components": COMPONENTS,
        "drivers": ["radic"],
        "actuators": ["sim"],
    }
    args.update(kw)
    return SecureRun.create(tmp_path / "secure", **args)  # type: ignore[arg-type]


def mode(path: Path) -> int:
    return stat.S_IMODE(path.stat().st_mode)


def test_every_file_is_0600_in_a_0700_directory(tmp_path: Path) -> None:
    old = os.umask(0o022)  # a usual umask must not widen anything
    try:
        run = make(tmp_path)
    finally:
        os.umask(old)
    assert mode(run.directory) == 0o700
    files = sorted(run.directory.iterdir())
    assert files == sorted(
        [run.dictionary_file, *(run.credentials_file(c) for c in run.components)]
    )
    assert {p.name: mode(p) for p in files} == {p.name: 0o600 for p in files}


def test_each_component_and_the_launcher_get_their_own_fresh_password(tmp_path: Path) -> None:
    run = make(tmp_path)
    assert run.components == (*COMPONENTS, LAUNCHER)
    creds = [run.credentials(c) for c in run.components]
    assert [c.user for c in creds] == list(run.components)
    passwords = [c.password for c in creds]
    assert len(set(passwords)) == len(passwords) and all(len(p) >= 32 for p in passwords)
    again = SecureRun.create(tmp_path / "next-run", "r1", COMPONENTS, ["radic"])
    assert not set(passwords) & {again.credentials(c).password for c in again.components}


def test_files_hold_what_router_and_components_read(tmp_path: Path) -> None:
    run = make(tmp_path)
    lines = run.dictionary_file.read_text().splitlines()
    assert dict(line.split(":", 1) for line in lines) == {
        c: run.credentials(c).password for c in run.components
    }
    for c in run.components:
        assert Credentials.load(run.credentials_file(c)) == run.credentials(c)
        assert json.loads(run.credentials_file(c).read_text())["user"] == c


def test_the_environment_names_a_file_and_never_holds_a_password(tmp_path: Path) -> None:
    run = make(tmp_path)
    env = run.env_for("planner")
    assert env == {CREDENTIALS_ENV: str(run.credentials_file("planner"))}
    secrets = {run.credentials(c).password for c in run.components}
    assert not any(p in v for p in secrets for v in env.values())
    assert Credentials.from_env(env) == run.credentials("planner")
    assert Credentials.from_env({}) is None and Credentials.from_env({CREDENTIALS_ENV: ""}) is None
    assert run.credentials("planner").password not in repr(run.credentials("planner"))
    assert run.credentials("planner").password not in repr(run)


def rules_by_id(acl: dict) -> dict[str, dict]:
    return {r["id"]: r for r in acl["rules"]}


def granted(acl: dict, user: str) -> set[str]:
    """The rule ids that apply to ``user``'s sessions."""
    subjects = {s["id"] for s in acl["subjects"] if user in s["usernames"]}
    return {r for p in acl["policies"] if subjects & set(p["subjects"]) for r in p["rules"]}


def test_acl_lets_only_the_driver_put_on_cmd_vel(tmp_path: Path) -> None:
    run = make(tmp_path)
    acl = run.acl()
    assert acl["enabled"] is True and acl["default_permission"] == "deny"
    rules = rules_by_id(acl)
    cmd = keys.cmd_vel("r1")
    on_cmd = {rid for rid, r in rules.items() if cmd in r["key_exprs"]}
    assert on_cmd == {"no-drive", "actuate"}
    assert rules["no-drive"] == {
        "id": "no-drive",
        "messages": ["put", "delete"],
        "flows": ["ingress"],
        "permission": "deny",
        "key_exprs": [cmd],
    }
    assert rules["actuate"]["permission"] == "allow" and rules["actuate"]["flows"] == ["egress"]
    # zenoh OR-s the allows of every subject a session matches: one subject per user keeps
    # a non-driver's deny from being overridden by another subject's allow
    users = [u for s in acl["subjects"] for u in s["usernames"]]
    assert sorted(users) == sorted(run.components)
    for user in run.components:
        assert {"control", "send"} <= granted(acl, user)
        assert ("no-drive" in granted(acl, user)) == (user != "radic")
    assert "actuate" in granted(acl, "sim") and "receive" not in granted(acl, "sim")
    assert all("receive" in granted(acl, u) for u in run.components if u != "sim")
    # liveliness tokens are '@' keys, which '**' does not match
    assert keys.alive_all() in rules["control"]["key_exprs"]


def test_every_robot_of_a_run_is_protected(tmp_path: Path) -> None:
    run = make(tmp_path, robot=["r1", "r2"])
    rules = rules_by_id(run.acl())
    want = [keys.cmd_vel("r1"), keys.cmd_vel("r2")]
    assert rules["no-drive"]["key_exprs"] == want == rules["actuate"]["key_exprs"]


def test_zenoh_accepts_the_router_and_client_config(tmp_path: Path) -> None:
    run = make(tmp_path)
    conf = zenoh_config(mode="router", listen=["tcp/127.0.0.1:7447"])
    run.apply(conf)  # zenoh validates the config's schema on insert
    parsed = json.loads(conf.get_json("access_control"))
    for subject in parsed["subjects"]:  # zenoh spells out the properties left unset
        for prop in [k for k, v in subject.items() if v is None]:
            del subject[prop]
    assert parsed == run.acl()
    assert json.loads(conf.get_json("transport/auth/usrpwd/dictionary_file")) == str(
        run.dictionary_file.resolve()
    )
    client = zenoh_config(credentials=run.credentials("sim"))
    assert json.loads(client.get_json("transport/auth/usrpwd/user")) == "sim"
    plain = zenoh_config()
    assert json.loads(plain.get_json("transport/auth/usrpwd/user")) is None
    assert json.loads(plain.get_json("access_control"))["enabled"] is False


@pytest.mark.parametrize(
    ("kw", "match"),
    [
        ({"drivers": ["nobody"]}, "not components of the run: nobody"),
        ({"actuators": ["ghost"]}, "ghost"),
        ({"components": ["sim", "sim"]}, "unique"),
        ({"components": ["a:b"]}, "invalid component"),
        ({"robot": "r/1"}, "invalid robot id"),
    ],
)
def test_create_refuses_bad_names(tmp_path: Path, kw: dict, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        make(tmp_path, **kw)


def test_create_refuses_a_used_or_shared_directory(tmp_path: Path) -> None:
    make(tmp_path)
    with pytest.raises(CredentialsError, match="fresh directory"):
        make(tmp_path)
    shared = tmp_path / "shared"
    shared.mkdir()
    shared.chmod(0o777)
    with pytest.raises(CredentialsError, match="writable by others"):
        SecureRun.create(shared, "r1", COMPONENTS, ["radic"])


def test_load_refuses_files_open_to_others_or_malformed(tmp_path: Path) -> None:
    path = tmp_path / "c.json"
    path.write_text(Credentials("sim", "pw").to_json())
    path.chmod(0o644)
    with pytest.raises(CredentialsError, match="chmod 600"):
        Credentials.load(path)
    path.chmod(0o600)
    assert Credentials.load(path) == Credentials("sim", "pw")
    for text in ["{", '{"user": "sim"}', '{"user": "", "password": "x"}', "[1]"]:
        path.write_text(text)
        with pytest.raises(CredentialsError):
            Credentials.load(path)
    with pytest.raises(CredentialsError, match="cannot read"):
        Credentials.load(tmp_path / "missing.json")


async def test_a_bad_credentials_variable_stops_the_bus_before_connecting(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setenv(CREDENTIALS_ENV, str(tmp_path / "missing.json"))
    with pytest.raises(BusError, match=CREDENTIALS_ENV):
        ZenohBus.open("sim", connect=["tcp/127.0.0.1:1"])
