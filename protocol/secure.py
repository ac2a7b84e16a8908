"""``--secure``: zenoh user/password authentication, and an ACL that lets only the driver drive.

The launcher makes fresh credentials for every run with :meth:`SecureRun.create`, hosts the
router with them (``protocol.router.open_router(listen, secure=run)``) and starts each
component with ``run.env_for(name)`` in its environment. No password is ever on a command
line or in an environment variable; they travel in files only their owner can read:

* ``<directory>/users`` (mode 0600): the router's user/password dictionary, one
  ``user:password`` line per component (zenoh's ``transport.auth.usrpwd.dictionary_file``).
* ``<directory>/<component>.json`` (mode 0600): one component's own
  ``{"user": ..., "password": ...}``. The environment variable :data:`CREDENTIALS_ENV`
  (``RADIC_ZENOH_CREDENTIALS``) holds its path, and :meth:`protocol.bus.ZenohBus.open`
  reads it, so every component built on the bus (a user's own included) authenticates with
  no change to its command line. :meth:`Credentials.load` refuses a file that group or
  others may read, as ssh does with keys.

The router refuses a session without valid credentials during the handshake: a client's
``zenoh.open`` fails at once ("Unable to connect to any of [...]"); a peer's opens but is
connected to nobody.

The ACL (zenoh's ``access_control``) has ``default_permission: deny`` and one subject per
component, matched by user name. Every subject may declare subscribers, queryables and
liveliness tokens, query and reply, on every key (``**`` and ``@alive/**``: ``**`` does not
match zenoh's verbatim ``@`` chunks), and may put and delete on every key, except that
only ``drivers`` may put or delete on ``robot/<id>/cmd_vel``. A denied put is dropped by the
router: the publisher is not told.

zenoh matches a rule by inclusion: a deny on ``robot/r1/cmd_vel`` does not cover a put on
the wildcard key ``robot/*/cmd_vel`` (or ``robot/**``), which the router still delivers to
``robot/r1/cmd_vel``'s subscribers. ``actuators`` (the components that execute
``cmd_vel``: the simulator) therefore receive puts on the exact ``cmd_vel`` keys only,
which no wildcard key is included by; other subscribers of ``cmd_vel`` (viewer, recorder)
may see such a put, but nothing moves.

::

    ValueError
    └── CredentialsError     a credentials file or directory cannot be used safely
"""

from __future__ import annotations

import json
import os
import secrets
import stat
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from protocol import keys

CREDENTIALS_ENV = "RADIC_ZENOH_CREDENTIALS"
"""Environment variable naming a component's credentials file (a path, never a password)."""

LAUNCHER = "launcher"
"""The launcher's own user: :meth:`SecureRun.create` always makes credentials for it."""

DICTIONARY = "users"
"""File name of the router's ``user:password`` dictionary inside the run's directory."""

_CONTROL = [
    "declare_subscriber",
    "declare_queryable",
    "query",
    "reply",
    "liveliness_token",
    "liveliness_query",
    "declare_liveliness_subscriber",
]
"""Every ACL message type except data (zenoh 1.x ``AclMessage``)."""

_DATA = ["put", "delete"]
_EVERYWHERE = ["**", keys.alive_all()]


class CredentialsError(ValueError):
    """A credentials file or directory cannot be used safely (missing, malformed, or
    readable or writable by others)."""


@dataclass(frozen=True)
class Credentials:
    """One zenoh user and password (``transport.auth.usrpwd``); ``repr`` hides the password."""

    user: str
    password: str = field(repr=False)

    def __post_init__(self) -> None:
        for what, value in (("user", self.user), ("password", self.password)):
            if not isinstance(value, str) or not value or value != value.strip():
                raise CredentialsError(f"{what} must be a non-empty string without edge spaces")
        if ":" in self.user or "\n" in self.user or "\n" in self.password:
            raise CredentialsError(f"user {self.user!r} must not contain ':' or a newline")

    @classmethod
    def load(cls, path: Path) -> Credentials:
        """Read a ``{"user": ..., "password": ...}`` JSON file that only its owner may read."""
        try:
            fd = os.open(path, os.O_RDONLY)
        except OSError as exc:
            raise CredentialsError(f"cannot read credentials {path}: {exc.strerror}") from exc
        with os.fdopen(fd, encoding="utf-8") as fh:
            mode = stat.S_IMODE(os.fstat(fh.fileno()).st_mode)
            if mode & 0o077:
                raise CredentialsError(
                    f"credentials {path} are open to others (mode {mode:04o}): chmod 600 {path}"
                )
            try:
                data = json.load(fh)
            except (ValueError, UnicodeDecodeError) as exc:
                raise CredentialsError(f"credentials {path} are not JSON: {exc}") from exc
        if not isinstance(data, dict) or not {"user", "password"} <= data.keys():
            raise CredentialsError(f'credentials {path} must be {{"user": ..., "password": ...}}')
        return cls(data["user"], data["password"])

    @classmethod
    def from_env(cls, environ: Mapping[str, str] | None = None) -> Credentials | None:
        """The credentials in the file :data:`CREDENTIALS_ENV` names, or None if it is unset."""
        path = (os.environ if environ is None else environ).get(CREDENTIALS_ENV, "")
        return cls.load(Path(path)) if path else None

    def to_json(self) -> str:
        """The file format :meth:`load` reads."""
        return json.dumps({"user": self.user, "password": self.password})

    def apply(self, conf: Any) -> None:
        """Make the zenoh Config ``conf`` authenticate as this user."""
        conf.insert_json5("transport/auth/usrpwd/user", json.dumps(self.user))
        conf.insert_json5("transport/auth/usrpwd/password", json.dumps(self.password))


def _write_private(path: Path, text: str) -> None:
    # O_EXCL|O_NOFOLLOW: never write through a planted file or link; 0600 from the start.
    flags = os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_NOFOLLOW", 0)
    try:
        fd = os.open(path, flags, 0o600)
    except FileExistsError as exc:
        raise CredentialsError(f"{path} exists: use a fresh directory per run") from exc
    with os.fdopen(fd, "w", encoding="utf-8") as fh:
        os.fchmod(fh.fileno(), 0o600)  # the umask may only have narrowed it; make it exact
        fh.write(text)


def _names(values: Sequence[str], what: str) -> tuple[str, ...]:
    if isinstance(values, str):
        raise TypeError(f"{what} must be a sequence of names, not the string {values!r}")
    for name in values:
        if not keys.is_chunk(name):
            raise CredentialsError(f"invalid {what[:-1]} name {name!r}")
    return tuple(values)


@dataclass(frozen=True)
class SecureRun:
    """One run's credentials and ACL. Make it with :meth:`create`; see the module docstring."""

    directory: Path
    robots: tuple[str, ...]
    components: tuple[str, ...]
    """Every user of the run, :data:`LAUNCHER` included, in creation order."""
    drivers: frozenset[str]
    actuators: frozenset[str]
    _credentials: Mapping[str, Credentials] = field(repr=False)

    @classmethod
    def create(
        cls,
        directory: Path,
        robot: str | Sequence[str],
        components: Sequence[str],
        drivers: Sequence[str],
        *,
        actuators: Sequence[str] = (),
    ) -> SecureRun:
        """Fresh random credentials for each of ``components`` and for :data:`LAUNCHER`,
        written to 0600 files in ``directory`` (made 0700 if missing; refused if others may
        write it or if the files exist already: use a fresh ``tempfile.mkdtemp()`` per
        run). Only ``drivers`` may put on ``robot/<robot>/cmd_vel`` (each robot's, for a
        sequence of robot ids); ``actuators`` (the simulator) receive puts only on those
        exact keys. Both name entries of ``components`` (or :data:`LAUNCHER`)."""
        robots = (robot,) if isinstance(robot, str) else tuple(robot)
        for rid in robots:
            keys.cmd_vel(rid)  # validates the id
        names = _names(components, "components")
        if LAUNCHER not in names:
            names = (*names, LAUNCHER)
        if len(set(names)) != len(names):
            raise CredentialsError(f"component names must be unique, got {list(components)}")
        drive = frozenset(_names(drivers, "drivers"))
        act = frozenset(_names(actuators, "actuators"))
        unknown = (drive | act) - set(names)
        if unknown:
            raise CredentialsError(f"not components of the run: {', '.join(sorted(unknown))}")

        directory = Path(directory)
        directory.mkdir(mode=0o700, parents=True, exist_ok=True)
        if stat.S_IMODE(directory.stat().st_mode) & 0o022:
            raise CredentialsError(
                f"{directory} is writable by others: use a private directory (mode 0700)"
            )
        creds = {name: Credentials(name, secrets.token_urlsafe(32)) for name in names}
        run = cls(directory, robots, names, drive, act, creds)
        _write_private(
            run.dictionary_file, "".join(f"{c.user}:{c.password}\n" for c in creds.values())
        )
        for name, cred in creds.items():
            _write_private(run.credentials_file(name), cred.to_json() + "\n")
        return run

    @property
    def dictionary_file(self) -> Path:
        """The router's ``user:password`` dictionary (0600)."""
        return self.directory / DICTIONARY

    def credentials_file(self, component: str) -> Path:
        """``component``'s own credentials file (0600)."""
        self._check(component)
        return self.directory / f"{component}.json"

    def credentials(self, component: str) -> Credentials:
        """``component``'s credentials, for a session opened in this process
        (``ZenohBus.open(..., credentials=run.credentials(LAUNCHER))``)."""
        self._check(component)
        return self._credentials[component]

    def launcher_credentials(self) -> Credentials:
        """The credentials of the launcher's own bus session."""
        return self.credentials(LAUNCHER)

    def env_for(self, component: str) -> dict[str, str]:
        """Environment variables that give ``component`` its credentials (a path only)."""
        return {CREDENTIALS_ENV: str(self.credentials_file(component))}

    def cmd_vel_keys(self) -> list[str]:
        """The keys only drivers may put on."""
        return [keys.cmd_vel(rid) for rid in self.robots]

    def acl(self) -> dict[str, Any]:
        """zenoh 1.x ``access_control``: default deny, one subject and policy per component."""
        cmd = self.cmd_vel_keys()
        rules = [
            _rule("control", _CONTROL, ["ingress", "egress"], "allow", _EVERYWHERE),
            _rule("send", _DATA, ["ingress"], "allow", ["**"]),
            _rule("receive", _DATA, ["egress"], "allow", ["**"]),
            _rule("no-drive", _DATA, ["ingress"], "deny", cmd),
            _rule("actuate", _DATA, ["egress"], "allow", cmd),
        ]
        subjects, policies = [], []
        for name in self.components:
            subjects.append({"id": f"user-{name}", "usernames": [name]})
            granted = ["control", "send"]
            if name not in self.drivers:
                granted.append("no-drive")
            granted.append("actuate" if name in self.actuators else "receive")
            policies.append(
                {"id": f"policy-{name}", "rules": granted, "subjects": [f"user-{name}"]}
            )
        return {
            "enabled": True,
            "default_permission": "deny",
            "rules": rules,
            "subjects": subjects,
            "policies": policies,
        }

    def router_config(self) -> dict[str, Any]:
        """What the router's zenoh config needs: config path -> JSON value, for
        ``conf.insert_json5(path, json.dumps(value))`` (see :meth:`apply`)."""
        return {
            "transport/auth/usrpwd/dictionary_file": str(self.dictionary_file.resolve()),
            "access_control": self.acl(),
        }

    def apply(self, conf: Any) -> None:
        """Insert :meth:`router_config` into the router's zenoh Config ``conf``."""
        for path, value in self.router_config().items():
            conf.insert_json5(path, json.dumps(value))

    def remove(self) -> None:
        """Delete the files :meth:`create` wrote (the directory stays)."""
        for path in [self.dictionary_file, *map(self.credentials_file, self.components)]:
            path.unlink(missing_ok=True)

    def _check(self, component: str) -> None:
        if component not in self._credentials:
            raise KeyError(f"{component!r} is not a component of this secure run")


def _rule(
    rule_id: str, messages: list[str], flows: list[str], permission: str, key_exprs: list[str]
) -> dict[str, Any]:
    return {
        "id": rule_id,
        "messages": messages,
        "flows": flows,
        "permission": permission,
        "key_exprs": key_exprs,
    }
