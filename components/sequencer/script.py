"""The sequencer's language: one discrete step per line (pure; no I/O).

::

    # a comment; blank lines are ignored, and so is anything after '#'
    goto PLACE          # a named place of the scenario's map
    goto X Y            # a map-frame point [m]
    face HEADING        # a map-frame heading [rad], counter-clockwise from the x axis
    face PLACE          # turn towards a place
    face X Y            # turn towards a point [m]
    wait SECONDS        # stand still for this long [s of sim time], > 0
    seek field          # go where the field detector reads the strongest transmission
    seek field S        # ... at least strength S [1], > 0 (else RADIC's default)

:func:`parse_line` turns one line into the fields of a :class:`protocol.messages.Step`
(``kind`` and the kind's fields: place, x, y, heading, seconds, strength);
:func:`parse_script` a whole script. With the scenario's
places known, a place name is checked and sent with its coordinates; without, it is sent
by name for RADIC to resolve. Errors are :class:`ScriptError`: the source (a file name or
``<stdin>``), the line number, the field (kind, place, x, y, heading, seconds, target,
strength) and what is wrong.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

__all__ = ["KINDS", "Line", "ScriptError", "parse_line", "parse_script"]

KINDS = ("goto", "face", "wait", "seek")
"""The step kinds, as the wire contract names them."""

Entry = dict[str, Any]


class ScriptError(ValueError):
    """A line of a script is wrong: ``source``, ``line`` (from 1), ``field``, ``detail``."""

    def __init__(self, source: str, line: int, field: str, detail: str) -> None:
        super().__init__(f"{source}:{line}: field '{field}': {detail}")
        self.source = source
        self.line = line
        self.field = field
        self.detail = detail


@dataclass(frozen=True)
class Line:
    """One step of a script: where it came from (``source``, ``line`` number), its
    ``text`` (without the comment) and its ``entry``: the wire step's fields."""

    source: str
    line: int
    text: str
    entry: Entry


def _number(token: str, source: str, line: int, field: str) -> float:
    try:
        value = float(token)
    except ValueError:
        raise ScriptError(source, line, field, f"expected a number, got {token!r}") from None
    if not math.isfinite(value):
        raise ScriptError(source, line, field, f"expected a finite number, got {token!r}")
    return value


def _is_number(token: str) -> bool:
    try:
        float(token)
    except ValueError:
        return False
    return True


def parse_line(
    text: str,
    line: int = 1,
    source: str = "<script>",
    places: Mapping[str, tuple[float, float]] | None = None,
) -> Line | None:
    """One line -> a :class:`Line`, or None for a blank or comment line; raises
    :class:`ScriptError`. ``places``: the scenario's named places (x, y [m]), or None
    when they are not known (names are then sent for RADIC to resolve)."""
    body = text.split("#", 1)[0].strip()
    if not body:
        return None
    tokens = body.split()
    kind, rest = tokens[0], tokens[1:]

    def err(field: str, detail: str) -> ScriptError:
        return ScriptError(source, line, field, detail)

    def place(name: str) -> Entry:
        if places is None:
            return {"kind": kind, "place": name}
        if name not in places:
            known = ", ".join(sorted(places)) or "none"
            raise err("place", f"no place {name!r} in the scenario (places: {known})")
        x, y = places[name]
        return {"kind": kind, "place": name, "x": float(x), "y": float(y)}

    def point() -> Entry:
        return {
            "kind": kind,
            "x": _number(rest[0], source, line, "x"),
            "y": _number(rest[1], source, line, "y"),
        }

    if kind not in KINDS:
        raise err("kind", f"unknown step {kind!r} (one of {', '.join(KINDS)})")
    if kind == "goto":
        if len(rest) == 1 and not _is_number(rest[0]):
            entry = place(rest[0])
        elif len(rest) == 2:
            entry = point()
        else:
            raise err("place", "goto takes a place name or two numbers X Y [m]")
    elif kind == "face":
        if len(rest) == 1 and _is_number(rest[0]):
            entry = {"kind": kind, "heading": _number(rest[0], source, line, "heading")}
        elif len(rest) == 1:
            entry = place(rest[0])
        elif len(rest) == 2:
            entry = point()
        else:
            raise err("heading", "face takes a heading [rad], a place name or two numbers X Y")
    elif kind == "wait":
        if len(rest) != 1:
            raise err("seconds", "wait takes one number of seconds")
        seconds = _number(rest[0], source, line, "seconds")
        if seconds <= 0:
            raise err("seconds", f"must be > 0 s, got {rest[0]}")
        entry = {"kind": kind, "seconds": seconds}
    else:
        if not rest or rest[0] != "field":
            got = repr(rest[0]) if rest else "nothing"
            raise err("target", f"seek looks for 'field' (the transmission), got {got}")
        if len(rest) > 2:
            raise err("strength", "seek field takes at most one number, the strength S")
        entry = {"kind": kind}
        if len(rest) == 2:
            strength = _number(rest[1], source, line, "strength")
            if strength <= 0:
                raise err("strength", f"must be > 0, got {rest[1]}")
            entry["strength"] = strength
    return Line(source, line, " ".join(tokens), entry)


def parse_script(
    text: str,
    source: str = "<script>",
    places: Mapping[str, tuple[float, float]] | None = None,
) -> list[Line]:
    """Every step of a script, in order; raises :class:`ScriptError` at the first wrong
    line (a script with no step at all is one too)."""
    out = []
    for i, raw in enumerate(text.splitlines(), start=1):
        step = parse_line(raw, i, source, places)
        if step is not None:
            out.append(step)
    if not out:
        raise ScriptError(source, 1, "kind", "the script has no step")
    return out
