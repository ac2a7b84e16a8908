"""A scenario's §5.4 transmission field: which points the field detector knows, how
strong each is, and what it reads anywhere.

The field points are the scenario's places named ``field-*`` (the stars of Fig. 7). Their
peak strengths [1] and the falloff [1/m] are the scenario's ``[field]`` table
(:mod:`sim.scenario`)::

    [field]
    falloff = 0.5                          # strength lost per metre [1/m]; optional
    strength = { field-1 = 0.6, field-3 = 1.0 }   # peak strengths; 1 for those not named

or, with ``--field-file FILE`` (:func:`load_field`), a TOML file of the same two keys.
Without either every point has strength 1 and the falloff is 0.5 /m, the field
detector's default. :func:`field_strength` evaluates the reading exactly as the field
detector does (it runs :class:`radic.virtual_sensors.FieldAdapter` on the core), so a
referee judging a run from ground truth uses the same field.

Errors (:class:`FieldFileError`, a ValueError) name the file and the field.
"""

from __future__ import annotations

import math
import tomllib
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from radic.core import NoBlocking, Radic
from radic.dead_reckoning import OdomPose
from radic.virtual_sensors import FieldAdapter, FieldPoint
from sim.scenario import FIELD_FALLOFF as DEFAULT_FALLOFF
from sim.scenario import FIELD_PREFIX

__all__ = [
    "FIELD_PREFIX",
    "DEFAULT_FALLOFF",
    "FieldFileError",
    "FieldSpec",
    "field_strength",
    "load_field",
    "scenario_field",
]


class FieldFileError(ValueError):
    """A field file cannot be used; the text names the file and the field."""


@dataclass(frozen=True)
class FieldSpec:
    """A transmission field: its ``points`` (map frame, with peak strengths) by place
    name in ``names``, and the ``falloff`` [1/m]."""

    points: tuple[FieldPoint, ...]
    names: tuple[str, ...]
    falloff: float = DEFAULT_FALLOFF

    def strongest(self) -> tuple[str, FieldPoint] | None:
        """The name and point of the highest peak (the first of equals), or None."""
        if not self.points:
            return None
        i = max(range(len(self.points)), key=lambda k: (self.points[k].strength, -k))
        return self.names[i], self.points[i]

    def strength_at(self, x: float, y: float) -> float:
        """The field detector's reading [1] at (x, y) [m, map frame]."""
        return field_strength(self.points, self.falloff, x, y)


def scenario_field(scenario: Any, path: str | Path | None = None) -> FieldSpec:
    """The field of ``scenario``: its ``field-*`` places with the strengths and falloff of
    its ``[field]`` table, or of the field file ``path`` when one is given (FieldFileError
    naming it and the field)."""
    if path is not None:
        return load_field(scenario.world.places, path=path)
    return _spec(scenario.world.places, scenario.field_strength, scenario.field_falloff)


def load_field(
    places: Mapping[str, tuple[float, float]], *, path: str | Path | None = None
) -> FieldSpec:
    """The field of the ``field-*`` ``places`` (x, y [m]) with the strengths and falloff of
    the field file ``path`` (None: strength 1 and the default falloff). Raises
    :class:`FieldFileError` naming the file and the field."""
    data: dict[str, Any] = _read(Path(path)) if path is not None else {}
    where = str(path)
    unknown = sorted(set(data) - {"falloff", "strength"})
    if unknown:
        raise FieldFileError(f"{where}: field '{unknown[0]}': unknown field (falloff, strength)")
    falloff = data.get("falloff", DEFAULT_FALLOFF)
    if not _positive(falloff):
        raise FieldFileError(f"{where}: field 'falloff': expected a number > 0 [1/m]")
    strengths = data.get("strength", {})
    if not isinstance(strengths, dict):
        raise FieldFileError(f"{where}: field 'strength': expected a table of name = strength")
    names = _names(places)
    for name, value in strengths.items():
        if name not in names:
            raise FieldFileError(
                f"{where}: field 'strength.{name}': no field point of that name "
                f"(places: {', '.join(names) or 'none'})"
            )
        if not _positive(value):
            raise FieldFileError(f"{where}: field 'strength.{name}': expected a number > 0")
    return _spec(places, strengths, float(falloff))


def _names(places: Mapping[str, tuple[float, float]]) -> tuple[str, ...]:
    return tuple(sorted(n for n in places if n.startswith(FIELD_PREFIX)))


def _spec(
    places: Mapping[str, tuple[float, float]], strengths: Mapping[str, float], falloff: float
) -> FieldSpec:
    names = _names(places)
    points = tuple(
        FieldPoint(float(places[n][0]), float(places[n][1]), float(strengths.get(n, 1.0)))
        for n in names
    )
    return FieldSpec(points, names, float(falloff))


def _read(path: Path) -> dict[str, Any]:
    try:
        return tomllib.loads(path.read_text(encoding="utf-8"))
    except OSError as exc:
        raise FieldFileError(f"{path}: cannot read: {exc.strerror}") from None
    except UnicodeDecodeError:
        raise FieldFileError(f"{path}: not UTF-8 text") from None
    except tomllib.TOMLDecodeError as exc:
        raise FieldFileError(f"{path}: not valid TOML: {exc}") from None


def _positive(value: Any) -> bool:
    return (
        isinstance(value, int | float)
        and not isinstance(value, bool)
        and math.isfinite(value)
        and value > 0
    )


def field_strength(points: Sequence[FieldPoint], falloff: float, x: float, y: float) -> float:
    """What the field detector reads [1] at (x, y) [m, map frame] among ``points`` with
    ``falloff`` [1/m]: the §5.4 adapter itself, on a core of its own at that pose."""
    if not points:
        return 0.0
    core = Radic(adapter=FieldAdapter(start_pose=(0.0, 0.0, 0.0), falloff=falloff))
    reading = core.update(0.0, OdomPose(0.0, x, y, 0.0), tuple(points), NoBlocking())
    return float(reading.strength)
