"""Roots of a scalar residual that is defined on part of an interval only.

A residual such as the lift-off conditions (13) of the paper, f(s) = L - L_d at theta2 = s, is
defined where a chain of conditions holds (a CoM point on the line exists, a lam_z = 0 state
exists, a touchdown exists, ...), and a root often sits right next to an edge of that domain,
where the neighbouring sample of a plain grid is undefined. :func:`find_roots` therefore

1. finds the edges of the domain: each condition of the chain is decided by the signs of
   continuous functions (:class:`Condition`), sampled inside the intervals the earlier
   conditions leave (their ends included), and every sign change of every function is located
   to ``edge_xtol`` (Brent's method, bisection where the function jumps); so a defined sliver
   between two edges closer than the sampling step is found;
2. samples f inside each defined interval on the same points, its ends included, and
   subdivides a cell where the samples around it come near zero with a turning point or a
   jump-like difference, down to where the midpoint is in line: near a pole, a jump, a turning
   point or a square-root edge;
3. refines every sign change by Brent's method and keeps it only where |f| <= ``ftol``: a sign
   change across a pole or a jump is reported as rejected, not as a root.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from scipy.optimize import brentq

from pinhop.errors import PlanningError

__all__ = [
    "Condition",
    "DefinedInterval",
    "RootSearch",
    "defined_intervals",
    "find_roots",
    "interval_roots",
]


@dataclass(frozen=True)
class Condition:
    """One condition of the residual's domain, decided by the signs of continuous functions.

    Attributes:
        name: what fails where the condition does not hold (an interval end's reason).
        values: s -> the functions' values; evaluated only where the earlier conditions hold.
        holds: the functions' values -> whether the condition holds (a function of their
            signs only, so that it can change only where one of them changes sign).
    """

    name: str
    values: Callable[[float], tuple[float, ...]]
    holds: Callable[[tuple[float, ...]], bool]


@dataclass(frozen=True)
class DefinedInterval:
    """A maximal interval [low, high] on which the residual is defined.

    Attributes:
        low: lower end (defined, within ``xtol`` of the edge).
        high: upper end (defined, within ``xtol`` of the edge).
        low_reason: the condition that fails just below ``low`` ("" at the searched range's end).
        high_reason: the condition that fails just above ``high`` ("" at the range's end).
    """

    low: float
    high: float
    low_reason: str
    high_reason: str


@dataclass(frozen=True)
class RootSearch:
    """The outcome of :func:`find_roots`.

    Attributes:
        roots: the roots, |f| <= ftol at each, ascending.
        rejected: sign changes of f that are no root (a pole or a jump), with f there.
        intervals: the defined intervals searched.
    """

    roots: list[float]
    rejected: list[tuple[float, float]]
    intervals: list[DefinedInterval]


def _sign_change(
    condition: Condition, j: int, a: float, va: tuple, b: float, vb: tuple, xtol: float
) -> list[tuple[float, tuple]]:
    """Both ends of a bracket of width <= 2 xtol of a sign change of the j-th function.

    Brent's method on the function, then a probe on either side of its answer; where the
    probes do not straddle the change (a jump, nan), bisection on the sign.
    """
    positive = va[j] > 0.0
    if math.isfinite(va[j]) and math.isfinite(vb[j]):
        try:
            root = brentq(lambda s: condition.values(s)[j], a, b, xtol=0.5 * xtol)
        except ValueError:  # nan inside
            root = math.nan
        left, right = max(a, root - 0.5 * xtol), min(b, root + 0.5 * xtol)
        if math.isfinite(root):
            v_left, v_right = tuple(condition.values(left)), tuple(condition.values(right))
            if (v_left[j] > 0.0) == positive and (v_right[j] > 0.0) != positive:
                return [(left, v_left), (right, v_right)]
    while b - a > xtol:
        m = 0.5 * (a + b)
        vm = tuple(condition.values(m))
        if (vm[j] > 0.0) == positive:
            a, va = m, vm
        else:
            b, vb = m, vm
    return [(a, va), (b, vb)]


def _grid(low: float, high: float, origin: float, step: float, min_cells: int) -> list[float]:
    """low, the points origin + k step inside (low, high), high; or min_cells even cells."""
    first, last = math.floor((low - origin) / step) + 1, math.ceil((high - origin) / step) - 1
    if last - first + 2 >= min_cells:
        return [low, *(origin + k * step for k in range(first, last + 1)), high]
    return [float(s) for s in np.linspace(low, high, min_cells + 1)]


def _split(
    condition: Condition,
    interval: DefinedInterval,
    origin: float,
    step: float,
    min_cells: int,
    xtol: float,
) -> list[DefinedInterval]:
    """The parts of ``interval`` where ``condition`` holds, their new ends to xtol.

    Samples at the interval's ends and at the points origin + k step inside it (shared by all
    conditions, so a cached evaluation serves each), or at ``min_cells`` even cells if fewer.
    """
    low, high = interval.low, interval.high
    grid = [low] if high == low else _grid(low, high, origin, step, min_cells)
    samples = [(s, tuple(condition.values(s))) for s in grid]
    points = [samples[0]]
    for (a, va), (b, vb) in itertools.pairwise(samples):
        for j in range(len(va)):
            if (va[j] > 0.0) != (vb[j] > 0.0):
                points += _sign_change(condition, j, a, va, b, vb, xtol)
        points.append((b, vb))
    points.sort(key=lambda p: p[0])
    parts = []
    start: float | None = None
    start_reason = interval.low_reason
    last = points[0][0]
    for s, values in points:
        if condition.holds(values):
            if start is None:
                start = s
        elif start is not None:
            parts.append(DefinedInterval(start, last, start_reason, condition.name))
            start = None
        if start is None:
            start_reason = condition.name
        last = s
    if start is not None:
        parts.append(DefinedInterval(start, last, start_reason, interval.high_reason))
    return parts


def defined_intervals(
    conditions: list[Condition],
    low: float,
    high: float,
    step: float,
    xtol: float = 1e-12,
    min_cells: int = 8,
) -> list[DefinedInterval]:
    """The intervals of [low, high] where every condition holds, each end to ``xtol``.

    The conditions are applied in order, each inside the intervals the earlier ones leave: its
    functions are sampled there (the ends included, cells of at most ``step`` and at least
    ``min_cells`` per interval) and every sign change of each function is located. A function
    is assumed to change sign at most once per cell; the sign changes of different functions
    may lie as close as they like (a defined sliver between two of them is found).

    Args:
        conditions: the domain's conditions, in the order they are evaluated.
        low: lower end of the search.
        high: upper end of the search.
        step: largest sampling cell (> 0).
        xtol: width of the bracket left at each edge.
        min_cells: fewest cells per interval.

    Raises:
        PlanningError: bad range or step.
    """
    if not (math.isfinite(low) and math.isfinite(high) and low < high):
        raise PlanningError(f"search range [{low}, {high}], expected finite low < high")
    if not (step > 0.0 and xtol > 0.0 and min_cells >= 1):
        raise PlanningError(f"{step=}, {xtol=}, {min_cells=}, expected > 0, > 0, >= 1")
    intervals = [DefinedInterval(low, high, "", "")]
    for condition in conditions:
        intervals = [
            part
            for interval in intervals
            for part in _split(condition, interval, low, step, min_cells, xtol)
        ]
    return intervals


def interval_roots(
    residual: Callable[[float], float],
    low: float,
    high: float,
    step: float,
    ftol: float = 1e-10,
    xtol: float = 1e-13,
    max_depth: int = 10,
    origin: float | None = None,
) -> tuple[list[float], list[tuple[float, float]]]:
    """Roots of ``residual`` on [low, high], where it is defined (ends included).

    The cells end at low, high and the points origin + k step between them (default origin:
    low), so that they share the samples of :func:`defined_intervals`. A cell whose
    neighbourhood may hide a zero (:func:`_suspect`) is subdivided (to ``max_depth``
    halvings) where the midpoint is not between the end values while a zero could hide there,
    or is far from their mean; each sign change is refined by brentq and kept if |f| <= ftol.

    Returns:
        (roots, rejected): the roots and the (s, f) of sign changes that are no root.
    """
    values: dict[float, float] = {}

    def f(s: float) -> float:
        if s not in values:
            values[s] = float(residual(s))
        return values[s]

    roots: list[float] = []
    rejected: list[tuple[float, float]] = []

    def settle(a: float, fa: float, b: float, fb: float) -> None:
        if fa == 0.0 or fb == 0.0:
            roots.append(a if fa == 0.0 else b)
            return
        s = brentq(f, a, b, xtol=xtol, rtol=4 * np.finfo(float).eps)
        value = f(s)
        if abs(value) <= ftol:
            roots.append(s)
        else:
            rejected.append((s, value))

    def scan(a: float, fa: float, b: float, fb: float, depth: int) -> None:
        if not (math.isfinite(fa) or math.isfinite(fb)):
            return
        if depth < max_depth:
            m = 0.5 * (a + b)
            fm = f(m)
            spread = max(fa, fb, fm) - min(fa, fb, fm)
            turning = not min(fa, fb) <= fm <= max(fa, fb)
            out_of_line = abs(fm - 0.5 * (fa + fb)) > 0.25 * abs(fb - fa)
            hides_zero = min(abs(fa), abs(fb), abs(fm)) < 2.0 * spread
            if not math.isfinite(fa + fb + fm) or (hides_zero and (turning or out_of_line)):
                scan(a, fa, m, fm, depth + 1)
                scan(m, fm, b, fb, depth + 1)
                return
        if math.isfinite(fa) and math.isfinite(fb) and fa * fb <= 0.0:
            settle(a, fa, b, fb)

    grid = _grid(low, high, low if origin is None else origin, step, 1)
    samples = [f(s) for s in grid]
    for k in range(len(grid) - 1):
        window = samples[max(0, k - 1) : k + 3]
        if _suspect(window, min(k, 1)):
            scan(grid[k], samples[k], grid[k + 1], samples[k + 1], 0)
        elif samples[k] * samples[k + 1] <= 0.0:
            settle(grid[k], samples[k], grid[k + 1], samples[k + 1])
    unique: list[float] = []
    for s in sorted(roots):
        if not unique or s - unique[-1] > 10.0 * xtol:
            unique.append(s)
    return unique, rejected


def _suspect(window: list[float], cell: int) -> bool:
    """Whether the cell (window[cell], window[cell + 1]) may hide a zero its ends do not show.

    From the samples around it: a nan, or, where the samples come near zero relative to their
    spread, a turning point or a difference across the cell far larger than its neighbours'.
    """
    if not all(math.isfinite(x) for x in window):
        return True
    spread = max(window) - min(window)
    if min(abs(x) for x in window) >= 2.0 * spread:
        return False
    steps = np.diff(window)
    turning = bool(np.any(steps[:-1] * steps[1:] < 0.0))
    others = [abs(x) for i, x in enumerate(steps) if i != cell]
    sharp = not others or abs(steps[cell]) > 2.0 * max(others)
    return turning or sharp


def find_roots(
    residual: Callable[[float], float],
    conditions: list[Condition],
    low: float,
    high: float,
    step: float,
    ftol: float = 1e-10,
    edge_xtol: float = 1e-10,
) -> RootSearch:
    """All roots of ``residual`` on [low, high], bracketed inside the domain where it is defined.

    Args:
        residual: f(s), finite where every condition holds.
        conditions: the conditions of the domain where f is defined, in evaluation order.
        low: lower end of the search.
        high: upper end of the search.
        step: largest sampling cell of the domain's functions and of the residual.
        ftol: a sign change is a root if |f| <= ftol there.
        edge_xtol: each domain edge is located to this width.
    """
    intervals = defined_intervals(conditions, low, high, step, edge_xtol)
    roots: list[float] = []
    rejected: list[tuple[float, float]] = []
    for interval in intervals:
        if interval.high == interval.low:
            value = residual(interval.low)
            if abs(value) <= ftol:
                roots.append(interval.low)
            continue
        found, lost = interval_roots(residual, interval.low, interval.high, step, ftol, origin=low)
        roots += found
        rejected += lost
    return RootSearch(sorted(roots), rejected, intervals)
