"""The compiled libraries as Python callables: a robot's step kernel's entries (ctypes) and any
dense CasADi function compiled to C.
"""

from __future__ import annotations

import ctypes
import os
import subprocess
import tempfile
from collections.abc import Callable, Sequence
from pathlib import Path

import casadi as ca
import numpy as np

from pinhop.compiled.build import _compile, _compiler, kernel_dir
from pinhop.compiled.expressions import WIDTH
from pinhop.errors import ModelError

__all__ = ["CompiledFunction", "StepKernel", "compile_function"]


class StepKernel:
    """The compiled entries of one robot (module docstring), as ctypes functions.

    Attributes:
        path: the shared library.
        stance_step, flight_step: ``(start, row, tau, h) -> int`` (0 on success).
        retorque: ``(row, tau) -> int``.
        stance_affine: ``(io) -> int``; stance_affine_many: ``(states, out, n) -> int``;
        stance_nearest: ``(io) -> int`` (:meth:`pinhop.control.qp.StanceQP.nearest_torque`'s
        closed form).
        surfaces: ``(p, row) -> int``; tick: ``(p, row, tau) -> int``;
        advance: ``(flight, p, rows, n, t, t_next, steps) -> int`` (module docstring);
        advance_packed: ``(args) -> int``, the same on its arguments packed by
        :data:`ADVANCE_ARGS` (one ctypes conversion instead of seven).
    """

    def __init__(self, path: Path) -> None:
        self.path = path
        library = ctypes.CDLL(str(path))
        address, double = ctypes.c_void_p, ctypes.c_double
        step = [address, address, double, double]
        self.stance_step = self._entry(library, "pinhop_stance_step", step)
        self.flight_step = self._entry(library, "pinhop_flight_step", step)
        self.retorque = self._entry(library, "pinhop_retorque_row", [address, double])
        self.stance_affine = self._entry(library, "pinhop_stance_affine", [address])
        many = [address, address, ctypes.c_long]
        self.stance_affine_many = self._entry(library, "pinhop_stance_affine_many", many)
        self.stance_nearest = self._entry(library, "pinhop_stance_nearest", [address])
        self.surfaces = self._entry(library, "pinhop_surfaces", [address, address])
        self.tick = self._entry(library, "pinhop_tick", [address, address, double])
        index = ctypes.c_long
        advance = [ctypes.c_int, address, address, index, double, double, index]
        self.advance = self._entry(library, "pinhop_advance", advance, index)
        self.advance_packed = self._entry(library, "pinhop_advance_packed", [address], index)

    @staticmethod
    def _entry(
        library: ctypes.CDLL, name: str, argtypes: Sequence[type], restype: type = ctypes.c_int
    ) -> Callable[..., int]:
        entry = getattr(library, name)
        entry.argtypes = argtypes
        entry.restype = restype
        return entry

    def row(self, phase: str, y: list[float], tau: float, h: float) -> np.ndarray:
        """One step's log row (:data:`LOG_COLUMNS`) from the state y (8) under tau [N m] over
        h [s] (a convenience: the simulator writes its log's rows in place)."""
        start, row = np.array(y, dtype=float), np.zeros(WIDTH)
        entry = self.stance_step if phase == "stance" else self.flight_step
        entry(start.ctypes.data, row.ctypes.data, tau, h)
        return row

    def affine(self, state: list[float]) -> list[float]:
        """(a0_1, a0_2, b_1, b_2, l0_x, l0_z, l1_x, l1_z) of the pinned stance at
        (theta1, theta2, theta1dot, theta2dot)."""
        io = np.zeros(12)
        io[:4] = state
        self.stance_affine(io.ctypes.data)
        return io[4:].tolist()


class CompiledFunction:
    """A CasADi function of dense inputs and outputs as compiled C (:func:`compile_function`):
    called with arrays (or floats), it returns float64 arrays of the outputs' shapes."""

    def __init__(self, function: ca.Function, path: Path) -> None:
        self.function, self.path = function, path
        entry = ctypes.CDLL(str(path)).pinhop_call
        entry.argtypes = [ctypes.c_void_p, ctypes.c_void_p]
        entry.restype = ctypes.c_int
        self._entry = entry
        self._in = [function.size_in(i) for i in range(function.n_in())]
        self._out = [function.size_out(i) for i in range(function.n_out())]

    def __call__(self, *args: np.ndarray | float) -> list[np.ndarray]:
        inputs = []
        for arg, shape in zip(args, self._in, strict=True):
            array = np.asarray(arg, dtype=float)
            if array.size != shape[0] * shape[1]:
                raise ModelError(
                    f"{self.function.name()}: an input of shape {array.shape}, expected {shape}"
                )
            inputs.append(np.ravel(array, order="F"))  # CasADi's column-major layout
        outputs = [np.empty(rows * cols) for rows, cols in self._out]
        pointers_in = (ctypes.c_void_p * len(inputs))(*(a.ctypes.data for a in inputs))
        pointers_out = (ctypes.c_void_p * len(outputs))(*(a.ctypes.data for a in outputs))
        if self._entry(ctypes.addressof(pointers_in), ctypes.addressof(pointers_out)):
            raise ModelError(f"{self.function.name()}: the compiled function failed")
        return [o.reshape(shape, order="F") for o, shape in zip(outputs, self._out, strict=True)]


def compile_function(function: ca.Function) -> CompiledFunction | ca.Function:
    """``function`` compiled to C (cached like the kernels, :func:`kernel_dir`), or
    ``function`` itself where no compiler is found, the build fails or an input or output is
    not dense. Either returns its outputs as arrays from array inputs: a drop-in for a CasADi
    function called from Python whose VM call costs more than its C (e.g. a ``mapaccum``
    scan: tracking tables)."""
    dense = all(function.sparsity_in(i).is_dense() for i in range(function.n_in()))
    dense = dense and all(function.sparsity_out(i).is_dense() for i in range(function.n_out()))
    compiler = _compiler()
    if not dense or compiler is None:
        return function
    generator = ca.CodeGenerator("pinhop_function", {"with_header": False})
    generator.add(function)
    n_in, n_out = function.n_in(), function.n_out()
    sizes = [max(int(n), 1) for n in (function.sz_arg(), function.sz_res())]
    sizes += [max(int(n), 1) for n in (function.sz_iw(), function.sz_w())]
    source = (
        generator.dump()
        + f"""
#include <stdlib.h>
/* the generated function on the caller's {n_in} inputs and {n_out} outputs, with its own
   argument, result and work arrays (nested calls use the arrays past them) */
CASADI_SYMBOL_EXPORT int pinhop_call(const casadi_real **inputs, casadi_real **outputs) {{
  const casadi_real **arg = malloc({sizes[0]} * sizeof(casadi_real *));
  casadi_real **res = malloc({sizes[1]} * sizeof(casadi_real *));
  casadi_int *iw = malloc({sizes[2]} * sizeof(casadi_int));
  casadi_real *w = malloc({sizes[3]} * sizeof(casadi_real));
  int i, status = 1;
  if (arg && res && iw && w) {{
    for (i = 0; i < {n_in}; i++) arg[i] = inputs[i];
    for (i = 0; i < {n_out}; i++) res[i] = outputs[i];
    status = {function.name()}(arg, res, iw, w, 0);
  }}
  free(arg);
  free(res);
  free(iw);
  free(w);
  return status;
}}
"""
    )
    for folder in (kernel_dir(), Path(tempfile.gettempdir()) / f"pinhop-kernels-{os.getuid()}"):
        try:
            return CompiledFunction(function, _compile(source, compiler, folder))
        except (OSError, subprocess.SubprocessError):
            continue
    return function
