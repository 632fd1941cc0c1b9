"""The kernels' C source: the generated CasADi functions, their ctypes entries and the simulator's
hand-written inner loop (event surfaces, ticks, advance).
"""

from __future__ import annotations

import casadi as ca

from pinhop.compiled.expressions import _C, WIDTH, _functions
from pinhop.robot.model import Acrobot
from pinhop.world import Ground

__all__ = ["surface_parameters"]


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

/* the phase's event functions of a row, into its G columns (pinhop.sim.sampled's _Surfaces):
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

/* c0 + c1 tau >= 0 intersected into [*low, *high] (pinhop.control.qp's _intersect, the same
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

/* the stance QP's tick in closed form (pinhop.control.qp.StanceQP.nearest_torque's fast path, in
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
   grid of pinhop.sim.sampled: step j ends at t + (t_next - t) / (steps - j), the last at t_next.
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
