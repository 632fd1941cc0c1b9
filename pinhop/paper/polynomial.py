"""Polynomials on Python floats: the one Horner convention of the paper's room.

Coefficients are read lowest degree first, ``c[0] + c[1] x + c[2] x^2 + ...``, the order of
:mod:`numpy.polynomial` (``numpy.polynomial.polynomial.polyval(x, c)`` is the vectorised
twin). The paper's references (the flight's theta2 path, phase B's s(t)) are evaluated at
every controller tick and integrator stage, where numpy's call overhead (about 10 us) would
dominate: hence a loop on floats.
"""

from __future__ import annotations

from collections.abc import Sequence

__all__ = ["horner"]


def horner(coefficients: Sequence[float], x: float) -> float:
    """The polynomial with ``coefficients`` (lowest degree first) at x, by Horner's rule.

    The highest coefficient is taken first: ``((c_n x + c_{n-1}) x + ...) x + c_0``.
    """
    value = 0.0
    for c in reversed(coefficients):
        value = value * x + c
    return value
