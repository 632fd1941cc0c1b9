"""Loading a robot's kernel, checked at load against Pinocchio (:mod:`pinhop.contact.laws`: flight
ABA, the stance's general KKT route) at seeded states; None where it disagrees or cannot be
built.
"""

from __future__ import annotations

import math
import os
import subprocess
import tempfile
from pathlib import Path

import numpy as np
import pinocchio as pin

from pinhop.compiled.binding import StepKernel
from pinhop.compiled.build import _compile, _compiler, kernel_dir
from pinhop.compiled.expressions import _C
from pinhop.compiled.source import _source
from pinhop.contact.laws import stance_dynamics
from pinhop.robot.model import Acrobot

__all__ = ["LOADED_KERNELS", "load_kernel"]
_CHECK_TOL = 1e-9  # relative agreement with Pinocchio asked of the compiled functions


def _agrees(kernel: StepKernel, robot: Acrobot) -> bool:
    """The compiled functions against Pinocchio at seeded states: the flight's ABA (the foot's
    acceleration included) and the stance's general KKT route
    (:func:`pinhop.contact.stance_dynamics`), at a torque and as affine maps, within
    :data:`_CHECK_TOL` of each quantity's size."""
    model, data = robot.model, robot.model.createData()
    rng = np.random.default_rng(12)
    unit = robot.actuation()

    def close(a: list[float], b: list[float]) -> bool:
        scale = max(1.0, *(abs(x) for x in b))
        return all(abs(x - z) <= _CHECK_TOL * scale for x, z in zip(a, b, strict=True))

    d, acc0, lam = _C["D"] + 4, _C["ACC0"], _C["LAM"]  # d: the accelerations in D
    for _ in range(4):
        q = np.array([*rng.normal(size=2), *rng.uniform(-math.pi, math.pi, size=2)])
        v = rng.normal(scale=3.0, size=4)
        tau = float(rng.normal(scale=10.0))
        row = kernel.row("flight", [*q, *v], tau, 0.0).tolist()
        flight = [*pin.aba(model, data, q, v, unit * tau), *pin.aba(model, data, q, v, 0 * unit)]
        if not close(row[d : d + 4] + row[acc0 : acc0 + 4], flight):
            return False
        v[:2] = 0.0
        row = kernel.row("stance", [*q, *v], tau, 0.0).tolist()
        at, free, one = (stance_dynamics(robot, q, v, x) for x in (tau, 0.0, 1.0))
        stance = [*at.a, *at.lam, *free.a[2:], *(one.a[2:] - free.a[2:])]
        stance += [*free.lam, *(one.lam - free.lam)]
        affine = kernel.affine([*q[2:], *v[2:]])
        if not close(row[d : d + 4] + row[lam : lam + 2] + affine, stance):
            return False
    return True


LOADED_KERNELS: dict[tuple[str, float], StepKernel | None] = {}
"""The kernels :func:`load_kernel` has loaded in this process, by (URDF text, g) (None: that
robot has none); clear it (or swap in an empty dict) to load afresh, e.g. after changing
``$CC`` or ``PINHOP_KERNEL_DIR``."""


def _load(robot: Acrobot) -> StepKernel | None:
    compiler = _compiler()
    if compiler is None:
        return None
    source = _source(robot)
    for folder in (kernel_dir(), Path(tempfile.gettempdir()) / f"pinhop-kernels-{os.getuid()}"):
        try:
            kernel = StepKernel(_compile(source, compiler, folder))
        except (OSError, subprocess.SubprocessError):
            continue
        return kernel if _agrees(kernel, robot) else None
    return None


def load_kernel(robot: Acrobot) -> StepKernel | None:
    """The robot's compiled kernel (built once per process and robot, compiled once per
    cache folder), or None: no C compiler, compiling failed, or the closed form disagrees
    with Pinocchio on this robot (module docstring)."""
    key = (robot.urdf_xml, robot.g)
    if key not in LOADED_KERNELS:
        LOADED_KERNELS[key] = _load(robot)
    return LOADED_KERNELS[key]
