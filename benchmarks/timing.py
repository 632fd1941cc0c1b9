"""Timing helper shared by the benchmark scripts (run them as ``python benchmarks/NAME.py``)."""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np


def median_us(fun: Callable[[], object], repeats: int = 2000) -> float:
    """Median wall time of ``fun()`` over ``repeats`` calls [us]."""
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        fun()
        times.append(time.perf_counter() - start)
    return 1e6 * float(np.median(times))
