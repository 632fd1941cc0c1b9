"""Compiled step kernels of the sampled simulator: the steps from a tick to the next in one C
call (and :func:`compile_function`, any dense CasADi function as C).

The sampled simulator (:mod:`pinhop.sim.sampled`) integrates between ticks with the fixed-step
Dormand-Prince order-5 formula (:data:`DP5_A`, :data:`DP5_B`). On Pinocchio's Python bindings a
step costs six dynamics evaluations, each a binding call plus list arithmetic; this module
writes the whole step, and what the simulator needs at its end, as one CasADi expression of the
closed-form model of :class:`pinhop.robot.symbolic.SymbolicAcrobot` (eq. (6) with the foot
pinned; eqs. (4) and (7) in flight, the foot following the CoM's parabola), generates C from it
and compiles it with the system's C compiler at first use into a cache folder
(:func:`kernel_dir`), so that a step is one ctypes call that writes one row of the simulator's
log (:data:`LOG_COLUMNS`).

The physics stays Pinocchio's: :func:`load_kernel` checks the compiled functions against
Pinocchio at seeded states of the robot (flight ABA, the stance's general KKT route) and gives
None where they disagree, where no compiler is found (``$CC``, else ``cc`` or ``gcc`` on the
PATH) or where compiling fails; the simulator then runs its Pinocchio route, the reference that
``tests/compiled/test_kernel.py`` holds this one to. CasADi's own virtual machine is no fallback: a
call from Python costs about 30 us even for an empty function (75 us for a step here), more than
the Pinocchio route's step.

Entries (all on float64 memory, addresses as ints):

- ``stance_step(start, row, tau, h)``, ``flight_step(...)``: one step of length h [s] under
  the held torque tau [N m] from the state (q, v) at ``start`` (8 values; in stance the foot's
  velocity is 0); writes the row's columns up to ``H`` (h = 0: the row at the start state);
- ``retorque(row, tau)``: the row's start derivative, start lam and tau under a new torque
  (a tick), from its affine maps;
- ``stance_affine(io)``: io[4:12] = :meth:`pinhop.contact.pinned.PinnedStance.affine` at
  io[:4] = (theta1, theta2, theta1dot, theta2dot); ``stance_affine_many(states, out, n)`` the
  same at n states (n x 4 in, n x 8 out); ``stance_nearest(io)`` that map with the stance
  QP's feasible torques and its reduced problem's stationary point (the controllers' tick,
  :meth:`pinhop.control.qp.StanceQP.nearest_torque`);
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

from pinhop.compiled.binding import CompiledFunction, StepKernel, compile_function
from pinhop.compiled.build import kernel_dir
from pinhop.compiled.check import load_kernel
from pinhop.compiled.expressions import ADVANCE_ARGS, DP5_A, DP5_B, LOG_COLUMNS, WIDTH
from pinhop.compiled.source import surface_parameters

__all__ = [
    "ADVANCE_ARGS",
    "DP5_A",
    "DP5_B",
    "LOG_COLUMNS",
    "WIDTH",
    "CompiledFunction",
    "StepKernel",
    "compile_function",
    "kernel_dir",
    "load_kernel",
    "surface_parameters",
]
