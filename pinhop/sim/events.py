"""Terminal event functions for ``scipy.integrate.solve_ivp``, with the attributes it reads.

``solve_ivp`` stops at a zero of an event function whose ``terminal`` attribute is true and
counts only crossings in the sign of its ``direction`` attribute. Setting those attributes on a
plain function is what scipy documents, but a type checker cannot see them; a
:class:`TerminalEvent` carries them as declared attributes.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

__all__ = ["EventFunction", "TerminalEvent"]

EventFunction = Callable[[float, NDArray[np.float64]], float]


@dataclass(frozen=True)
class TerminalEvent:
    """An event g(t, y) that ends the integration where it crosses zero.

    Attributes:
        function: g(t, y), t [s], y the integrator's state.
        direction: crossings counted: -1 falling, +1 rising, 0 both.
        terminal: always True (read by ``solve_ivp``).
    """

    function: EventFunction
    direction: float
    terminal: bool = True

    def __call__(self, t: float, y: NDArray[np.float64]) -> float:
        return self.function(t, y)
