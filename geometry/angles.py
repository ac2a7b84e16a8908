"""Angle wrapping, one convention for the whole project: [-pi, pi).

``(a + pi) mod 2 pi - pi`` with a floor modulo (Python's ``%``, numpy's ``remainder``),
so pi itself maps to -pi. This differs from ``atan2(sin a, cos a)``, which gives
(-pi, pi] and rounds through sin and cos; use this function for headings and bearings
that are compared or differenced.
"""

from __future__ import annotations

import math
from typing import overload

import numpy as np

__all__ = ["TWO_PI", "wrap_angle"]

TWO_PI = 2.0 * math.pi
"""A full turn [rad]."""


@overload
def wrap_angle(a: float) -> float: ...
@overload
def wrap_angle(a: np.ndarray) -> np.ndarray: ...


def wrap_angle(a: float | np.ndarray) -> float | np.ndarray:
    """Angle(s) ``a`` [rad] wrapped to [-pi, pi) [rad].

    A Python int or float gives a float by Python arithmetic (inf and nan give nan, with
    no warning); an ``np.float64`` stays one. Anything else (an array, a list, another
    numpy scalar) goes through numpy and keeps its shape; element by element the value
    is the same as the scalar path's (both take a floor modulo).
    """
    if isinstance(a, int | float):
        return (a + math.pi) % TWO_PI - math.pi
    return (np.asarray(a) + math.pi) % TWO_PI - math.pi
