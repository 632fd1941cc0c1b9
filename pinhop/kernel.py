"""Compiled step kernels of the sampled simulator: the steps from a tick to the next in one C
call (and :func:`compile_function`, any dense CasADi function as C).

The sampled simulator (:mod:`pinhop.sampled`) integrates between ticks with the fixed-step
Dormand-Prince order-5 formula (:data:`DP5_A`, :data:`DP5_B`). On Pinocchio's Python bindings a
step costs six dynamics evaluations, each a binding call plus list arithmetic; this module
writes the whole step, and what the simulator needs at its end, as one CasADi expression of the
closed-form model of :class:`pinhop.plan.symbolic.SymbolicAcrobot` (eq. (6) with the foot
pinned; eqs. (4) and (7) in flight, the foot following the CoM's parabola), generates C from it
and compiles it with the system's C compiler at first use into a cache folder
(:func:`kernel_dir`), so that a step is one ctypes call that writes one row of the simulator's
log (:data:`COLUMNS`).

The physics stays Pinocchio's: :func:`load_kernel` checks the compiled functions against
Pinocchio at seeded states of the robot (flight ABA, the stance's general KKT route) and gives
None where they disagree, where no compiler is found (``$CC``, else ``cc`` or ``gcc`` on the
PATH) or where compiling fails; the simulator then runs its Pinocchio route, the reference that
``tests/test_kernel.py`` holds this one to. CasADi's own virtual machine is no fallback: a call
from Python costs about 30 us even for an empty function (75 us for a step here), more than
the Pinocchio route's step.

Entries (all on float64 memory, addresses as ints):

- ``stance_step(start, row, tau, h)``, ``flight_step(...)``: one step of length h [s] under
  the held torque tau [N m] from the state (q, v) at ``start`` (8 values; in stance the foot's
  velocity is 0); writes the row's columns up to ``H`` (h = 0: the row at the start state);
- ``retorque(row, tau)``: the row's start derivative, start lam and tau under a new torque
  (a tick), from its affine maps;
- ``stance_affine(io)``: io[4:12] = :meth:`pinhop.contact.PinnedStance.affine` at
  io[:4] = (theta1, theta2, theta1dot, theta2dot); ``stance_affine_many(states, out, n)`` the
  same at n states (n x 4 in, n x 8 out); ``stance_nearest(io)`` that map with the stance
  QP's feasible torques and its reduced problem's stationary point (the controllers' tick,
  :meth:`pinhop.qp.StanceQP.nearest_torque`);
- the simulator's inner loop, hand-written around those: ``surfaces(p, row)`` the phase's event
  functions (:func:`surface_parameters`), ``tick(p, row, tau)`` retorque and surfaces, and
  ``advance(flight, p, rows, n, t, t_next, steps)`` the steps from row n to the next tick,
  which stops at the first step whose end crosses an event surface (the simulator then
  locates the event with single steps); ``advance_packed(args)`` the same with its
  arguments in one record (:data:`ADVANCE_ARGS`: ctypes converts each argument of a call,
  about 1 us for advance's seven here).

Measured here (one shared core): a ctypes call costs about 0.8 us plus about 0.3 us per
argument it converts, the C of a step about 1.4 us; a tick of the sampled simulator (a held
torque, no events; CPU time) about 9.3 us in stance and 7.3 us in flight (11.7 and 9.3 us
with advance's seven arguments converted at each call), on the Pinocchio route 120-140 us
(as before this module); a robot's first build about 1.3 s, then 0.05 s to load it from
the cache.
"""

from __future__ import annotations

import ctypes
import hashlib
import math
import os
import platform
import shutil
import struct
import subprocess
import tempfile
from collections.abc import Callable, Sequence
from pathlib import Path

import casadi as ca
import numpy as np
import pinocchio as pin

from pinhop.contact import stance_dynamics
from pinhop.errors import ModelError
from pinhop.model import Acrobot
from pinhop.plan.symbolic import SymbolicAcrobot
from pinhop.world import Ground

__all__ = [
    "ADVANCE_ARGS",
    "COLUMNS",
    "DP5_A",
    "DP5_B",
    "WIDTH",
    "CompiledFunction",
    "StepKernel",
    "compile_function",
    "kernel_dir",
    "load_kernel",
    "surface_parameters",
]

DP5_A = (
    (),
    (1 / 5,),
    (3 / 40, 9 / 40),
    (44 / 45, -56 / 15, 32 / 9),
    (19372 / 6561, -25360 / 2187, 64448 / 6561, -212 / 729),
    (9017 / 3168, -355 / 33, 46732 / 5247, 49 / 176, -5103 / 18656),
)
"""Dormand-Prince 5(4)'s stage coefficients a_ij (row i: stage i + 1)."""
DP5_B = (35 / 384, 0.0, 500 / 1113, 125 / 192, -2187 / 6784, 11 / 84)
"""Its order-5 weights b_i (no error estimate: the step is fixed)."""

COLUMNS = {
    "Y": 0,  # the state (q, v) at the step's end (8)
    "D": 8,  # its derivative under the step's torque (8): the end slope of the step's Hermite
    "LAM": 16,  # lam (eq. (6)) under the step's torque (2) [N]; 0 in flight
    "ACC0": 18,  # the generalized acceleration at zero torque (4)
    "ACC1": 22,  # ... per unit torque (4): a = a0 + a1 tau
    "LAM0": 26,  # lam at zero torque (2) [N]
    "LAM1": 28,  # ... per unit torque (2) [N/(N m)]
    "POINTS": 30,  # elbow (x, z) and tip (x, z) [m]
    "DS": 34,  # the derivative under the torque that acts after the row (8): the start slope
    "LAMS": 42,  # lam under that torque (2) [N]
    "TAU": 44,  # that torque [N m]
    "H": 45,  # the step's length [s]
    "T": 46,  # the time [s]
    "G": 47,  # the phase's event functions (up to 5; :func:`surface_parameters`)
}
"""Columns of a log row: the step entries write up to ``H``; ``retorque`` rewrites ``DS``,
``LAMS`` and ``TAU``; ``advance`` writes ``T`` and ``G``."""
WIDTH = 52
ADVANCE_ARGS = struct.Struct("@qqqPPdd")
"""The ``advance_packed`` entry's record: flight, n, steps, the event parameters' and the
rows' addresses, t, t_next (native layout: the C struct's)."""
_C = COLUMNS
_CHECK_TOL = 1e-9  # relative agreement with Pinocchio asked of the compiled functions
# -O2 ran no faster here and compiles 40 % longer; no fused multiply-adds, so that the time
# grid's arithmetic is Python's to the bit
_FLAGS = ("-O1", "-ffp-contract=off", "-fPIC", "-shared")


def _dp5_step(f: ca.Function, y: ca.MX, tau: ca.MX, h: ca.MX) -> ca.MX:
    """One Dormand-Prince order-5 step of y' = f(y, tau) of length h [s], symbolically (each
    stage a call of f; expanded into one SX function, whose C runs 15-50 % faster here than the
    calls', for a first build of 1.3 s instead of 0.7 s)."""
    stages: list[ca.MX] = []
    for row in DP5_A:
        increment = sum((a * k for a, k in zip(row, stages, strict=False)), ca.MX.zeros(8))
        stages.append(f(y + h * increment, tau))
    return y + h * sum((b * k for b, k in zip(DP5_B, stages, strict=True)), ca.MX.zeros(8))


def _functions(robot: Acrobot) -> dict[str, ca.Function]:
    """The kernel's CasADi functions of the robot, by entry name."""
    sym = SymbolicAcrobot(robot)
    y, tau = ca.SX.sym("y", 8), ca.SX.sym("tau")
    zero2 = ca.SX.zeros(2)

    def stance(y: ca.SX, tau: ca.SX | float) -> tuple[ca.SX, ca.SX]:
        acc, lam = sym.stance(y[2:4], y[6:8], tau)
        return ca.vertcat(zero2, y[6:8], zero2, acc), lam

    def flight(y: ca.SX, tau: ca.SX | float) -> tuple[ca.SX, ca.SX]:
        acc = sym.flight(y[2:4], y[6:8], tau)
        foot = ca.vertcat(0, -sym.g) - sym.com_offset_accel(y[2:4], y[6:8], acc)
        return ca.vertcat(y[4:8], foot, acc), zero2

    functions = {}
    for name, rhs in (("stance", stance), ("flight", flight)):
        f = ca.Function(f"{name}_rhs", [y, tau], [rhs(y, tau)[0]])
        rate, lam = rhs(y, tau)
        rate0, lam0 = rhs(y, 0.0)
        points = sym.points(y[2:4]) + ca.repmat(y[:2], 2, 1)
        at_state = ca.vertcat(
            rate, lam, rate0[4:], ca.jacobian(rate[4:], tau), lam0, ca.jacobian(lam, tau),
            points, rate, lam, tau,
        )  # fmt: skip
        end = ca.Function(f"{name}_end", [y, tau], [ca.densify(at_state)])  # after Y
        ym, taum, hm = ca.MX.sym("y", 8), ca.MX.sym("tau"), ca.MX.sym("h")
        y1 = _dp5_step(f, ym, taum, hm)
        columns = ca.vertcat(y1, end(y1, taum), hm)
        step = ca.Function(f"pinhop_{name}", [ym, taum, hm], [columns])
        functions[f"{name}_step"] = step.expand()  # inlined: shared subexpressions across stages
    row = ca.SX.sym("row", _C["DS"])
    acc = row[_C["ACC0"] : _C["ACC0"] + 4] + tau * row[_C["ACC1"] : _C["ACC1"] + 4]
    lam = row[_C["LAM0"] : _C["LAM0"] + 2] + tau * row[_C["LAM1"] : _C["LAM1"] + 2]
    start = ca.vertcat(row[_C["D"] : _C["D"] + 4], acc, lam, tau)
    functions["retorque"] = ca.Function("pinhop_retorque", [row, tau], [start])
    state = ca.SX.sym("x", 4)
    acc, lam = sym.stance(state[:2], state[2:], 0.0)
    unit, lam_unit = sym.stance(state[:2], state[2:], tau)
    affine = ca.vertcat(acc, ca.jacobian(unit, tau), lam, ca.jacobian(lam_unit, tau))
    functions["stance_affine"] = ca.Function("pinhop_affine", [state], [ca.densify(affine)])
    return functions


def _entry(f: ca.Function, name: str, params: str, args: list[str], result: str) -> str:
    """A C entry ``name(params)`` that calls the generated ``f`` on ``args`` and writes its
    output at ``result``, with the work arrays on the stack (reentrant)."""
    sizes = [max(int(n), 1) for n in (f.sz_arg(), f.sz_res(), f.sz_iw(), f.sz_w())]
    set_args = "".join(f"  arg[{i}] = {a};\n" for i, a in enumerate(args))
    return f"""
CASADI_SYMBOL_EXPORT int {name}({params}) {{
  const casadi_real *arg[{sizes[0]}];
  casadi_real *res[{sizes[1]}];
  casadi_int iw[{sizes[2]}];
  casadi_real w[{sizes[3]}];
{set_args}  res[0] = {result};
  return {f.name()}(arg, res, iw, w, 0);
}}
"""


_LOOP = """
#include <stdint.h>

/* the phase's event functions of a row, into its G columns (pinhop.sampled's _Surfaces):
   p = (kind: 0 stance, 1 stance with the cone, 2 flight; mu; shift; n edges; the edges;
   the n + 1 heights); returns how many */
static double pinhop_height(const double *p, double x) {
  long n = (long)p[3], i = 0;
  while (i < n && p[4 + i] <= x) i++; /* bisect_right */
  return p[4 + n + i];
}

CASADI_SYMBOL_EXPORT int pinhop_surfaces(const double *p, double *row) {
  double *g = row + G_, lam_x = row[LAMS_], lam_z = row[LAMS_ + 1];
  int kind = (int)p[0];
  g[0] = row[POINTS_ + 1] - pinhop_height(p, row[POINTS_]);
  g[1] = row[POINTS_ + 3] - pinhop_height(p, row[POINTS_ + 2]);
  if (kind == 2) {
    g[2] = row[1] - pinhop_height(p, row[0]) + p[2];
    return 3;
  }
  g[2] = lam_z + p[2];
  if (kind == 0) return 3;
  g[3] = p[1] * lam_z - lam_x;
  g[4] = p[1] * lam_z + lam_x;
  return 5;
}

/* the stance's affine map at n states (theta1, theta2, theta1dot, theta2dot) (n x 4), into
   out (n x 8) */
CASADI_SYMBOL_EXPORT int pinhop_stance_affine_many(const double *states, double *out, long n) {
  double io[12];
  long i;
  int j;
  for (i = 0; i < n; i++) {
    for (j = 0; j < 4; j++) io[j] = states[4 * i + j];
    if (pinhop_stance_affine(io)) return 1;
    for (j = 0; j < 8; j++) out[8 * i + j] = io[4 + j];
  }
  return 0;
}

/* c0 + c1 tau >= 0 intersected into [*low, *high] (pinhop.qp's _intersect, the same
   comparisons); returns 1 where the line holds nowhere */
static int pinhop_line(double c0, double c1, double scale, double *low, double *high) {
  double tiny = 1e-14 * scale, root;
  if (c1 > tiny) {
    root = -c0 / c1;
    if (root > *low) *low = root;
  } else if (c1 < -tiny) {
    root = -c0 / c1;
    if (root < *high) *high = root;
  } else if (c0 < -1e-12 * scale) {
    return 1;
  }
  return 0;
}

/* the stance QP's tick in closed form (pinhop.qp.StanceQP.nearest_torque's fast path, in
   its operation order): io = (lambda_min, mu (inf: no cone), torque_limit, the tolerances'
   least scale, eps, w; theta1, theta2, theta1dot, theta2dot, the desired torque), then
   written: the affine map (8), low, high, the reduced problem's stationary torque. Returns
   0 where that torque lies strictly inside (low, high), 1 where a bound binds or no torque
   is feasible (the caller solves the QP), -1 where the affine map failed */
CASADI_SYMBOL_EXPORT int pinhop_stance_nearest(double *io) {
  const double lmin = io[0], mu = io[1], limit = io[2], eps = io[4], w = io[5];
  double state[12], *a = io + 11, *out = io + 19, scale = io[3], low = -limit, high = limit;
  double num, den, target, desired = io[10];
  int j, empty;
  for (j = 0; j < 4; j++) state[j] = io[6 + j];
  if (pinhop_stance_affine(state)) return -1;
  for (j = 0; j < 8; j++) a[j] = state[4 + j];
  if (fabs(a[4]) > scale) scale = fabs(a[4]);
  if (fabs(a[5]) > scale) scale = fabs(a[5]);
  empty = pinhop_line(a[5] - lmin, a[7], scale, &low, &high);
  if (isfinite(mu))
    empty = empty || pinhop_line(mu * a[5] - a[4], mu * a[7] - a[6], scale, &low, &high)
            || pinhop_line(mu * a[5] + a[4], mu * a[7] + a[6], scale, &low, &high);
  num = eps * (a[2] * a[0] + a[3] * a[1] + a[6] * a[4] + a[7] * a[5]);
  den = eps * (a[2] * a[2] + a[3] * a[3] + 1.0 + a[6] * a[6] + a[7] * a[7]);
  target = a[1] + a[3] * desired;
  num += w * a[3] * (a[1] + (0.0 - target));
  den += w * a[3] * a[3];
  out[0] = low;
  out[1] = high;
  out[2] = -num / den;
  return empty || !(low < out[2] && out[2] < high);
}

/* a tick: the row under the new torque, then its event functions */
CASADI_SYMBOL_EXPORT int pinhop_tick(const double *p, double *row, double tau) {
  if (pinhop_retorque_row(row, tau)) return -1;
  return pinhop_surfaces(p, row);
}

/* the steps from row n to the tick time t_next under the held torque of row n (its TAU), the
   grid of pinhop.sampled: step j ends at t + (t_next - t) / (steps - j), the last at t_next.
   Returns steps (all taken), j < steps (step j's row, n + j + 1, crossed an event surface:
   some G went from >= 0 to < 0) or -(j + 1) (step j's state is not finite) */
CASADI_SYMBOL_EXPORT long pinhop_advance(int flight, const double *p, double *rows, long n,
                                         double t, double t_next, long steps) {
  long j;
  int i, m;
  for (j = 0; j < steps; j++) {
    double t_step = j == steps - 1 ? t_next : t + (t_next - t) / (double)(steps - j);
    double *prev = rows + n * WIDTH_, *row = prev + WIDTH_, low = 0.0;
    if (flight) pinhop_flight_step(prev, row, prev[TAU_], t_step - t);
    else pinhop_stance_step(prev, row, prev[TAU_], t_step - t);
    row[T_] = t_step;
    for (i = 0; i < 8; i++) if (!isfinite(row[i])) return -(j + 1);
    m = pinhop_surfaces(p, row);
    for (i = 0; i < m; i++) if (row[G_ + i] < low) low = row[G_ + i];
    if (low < 0.0)
      for (i = 0; i < m; i++) if (row[G_ + i] < 0.0 && prev[G_ + i] >= 0.0) return j;
    t = t_step;
    n++;
  }
  return steps;
}

/* advance's arguments as one record: one ctypes argument instead of seven (their
   conversions cost more than the step itself) */
typedef struct {
  int64_t flight, n, steps;
  const double *p;
  double *rows;
  double t, t_next;
} pinhop_advance_args;

CASADI_SYMBOL_EXPORT long pinhop_advance_packed(const pinhop_advance_args *a) {
  return pinhop_advance((int)a->flight, a->p, a->rows, (long)a->n, a->t, a->t_next,
                        (long)a->steps);
}
"""


def _loop() -> str:
    """The hand-written entries (the event functions, the tick, the steps to a tick), with
    the row's column offsets."""
    names = ["G", "LAMS", "POINTS", "TAU", "T"]
    defines = "".join(f"#define {c}_ {_C[c]}\n" for c in names) + f"#define WIDTH_ {WIDTH}\n"
    return defines + _LOOP


def _source(robot: Acrobot) -> str:
    """The kernel's C source: the generated functions and their entries."""
    functions = _functions(robot)
    generator = ca.CodeGenerator("pinhop_kernel", {"with_header": False})
    for f in functions.values():
        generator.add(f)
    source = generator.dump()
    step = "const double *start, double *row, double tau, double h"
    for phase in ("stance", "flight"):
        f = functions[f"{phase}_step"]
        source += _entry(f, f"pinhop_{phase}_step", step, ["start", "&tau", "&h"], "row")
    retorque = functions["retorque"]
    source += _entry(
        retorque, "pinhop_retorque_row", "double *row, double tau", ["row", "&tau"],
        f"row + {_C['DS']}",
    )  # fmt: skip
    affine = functions["stance_affine"]
    source += _entry(affine, "pinhop_stance_affine", "double *io", ["io"], "io + 4")
    return source + _loop()


def surface_parameters(kind: int, mu: float, shift: float, ground: Ground) -> list[float]:
    """The event functions' parameters ``p`` of the ``surfaces``, ``tick`` and ``advance``
    entries: kind (0 stance, 1 stance with the friction cone, 2 flight), mu, the hysteresis
    shift [N or m], the ground's edges and heights [m]."""
    return [float(kind), mu, shift, float(len(ground.edges)), *ground.edges, *ground.heights]


def kernel_dir() -> Path:
    """The compiled kernels' cache folder: ``$PINHOP_KERNEL_DIR``, else
    ``$XDG_CACHE_HOME/pinhop/kernels`` or ``~/.cache/pinhop/kernels``."""
    explicit = os.environ.get("PINHOP_KERNEL_DIR")
    if explicit:
        return Path(explicit)
    base = os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache"
    return Path(base) / "pinhop" / "kernels"


def _compiler() -> str | None:
    """The C compiler: ``$CC`` if set (found on the PATH), else ``cc`` or ``gcc``."""
    names = [os.environ["CC"]] if os.environ.get("CC") else ["cc", "gcc"]
    for name in names:
        path = shutil.which(name)
        if path is not None:
            return path
    return None


def _compile(source: str, compiler: str, folder: Path) -> Path:
    """The shared library of ``source`` in ``folder``, compiled unless a file of the same key
    (source, compiler, flags, platform) is there. Raises OSError or SubprocessError."""
    key = hashlib.sha256(
        "\n".join([source, compiler, *_FLAGS, platform.machine(), platform.system()]).encode()
    ).hexdigest()[:24]
    library = folder / f"pinhop_kernel_{key}.so"
    if library.is_file():
        return library
    folder.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(dir=folder) as build:
        c_file = Path(build) / "kernel.c"
        c_file.write_text(source)
        built = Path(build) / "kernel.so"
        subprocess.run(
            [compiler, *_FLAGS, "-o", str(built), str(c_file), "-lm"],
            check=True,
            capture_output=True,
            timeout=300,
        )
        os.replace(built, library)  # atomic: another process may build the same key at once
    return library


class StepKernel:
    """The compiled entries of one robot (module docstring), as ctypes functions.

    Attributes:
        path: the shared library.
        stance_step, flight_step: ``(start, row, tau, h) -> int`` (0 on success).
        retorque: ``(row, tau) -> int``.
        stance_affine: ``(io) -> int``; stance_affine_many: ``(states, out, n) -> int``;
        stance_nearest: ``(io) -> int`` (:meth:`pinhop.qp.StanceQP.nearest_torque`'s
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
        """One step's log row (:data:`COLUMNS`) from the state y (8) under tau [N m] over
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


_KERNELS: dict[tuple[str, float], StepKernel | None] = {}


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
    if key not in _KERNELS:
        _KERNELS[key] = _load(robot)
    return _KERNELS[key]
