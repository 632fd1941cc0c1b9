"""Hybrid simulator: stance <-> flight on physical events, with the touchdown impact.

The simulator integrates the true Pinocchio dynamics, never a controller's own model, in the
world the caller sets up (:class:`pinhop.world.World`: the ground's height profile and one
friction coefficient mu, 1 by default, for every stance instant and every impact):

- stance: the foot pinned, eq. (6), through :class:`pinhop.contact.pinned.PinnedStance` (the
  fixed-base acrobot from Pinocchio's crba and nle; equal to :func:`pinhop.contact.stance_dynamics`,
  the general KKT route, to rounding);
- flight: the free robot, eq. (4), through Pinocchio's ABA.

Events, each located by root finding on the integrated motion (:mod:`pinhop.sim.hybrid` says what
each one does):

- ``liftoff``: lam_z reaches 0 from above, or a stance would need lam_z < 0 from its start
  (after a touchdown, or a torque step at a tick). Taken only if consistent: with the flight
  torque at that state the free foot must accelerate away from the ground (DESIGN.md,
  Findings); otherwise an ``inconsistent_liftoff`` event ends the run.
- ``touchdown``: the foot reaches the ground height under it while descending; the inelastic
  no-slip impact :func:`pinhop.contact.touchdown_impact` maps the velocity, the foot is placed
  on the ground (z = h(x)), and stance begins. An impulse that would pull ends the run
  (``inconsistent_touchdown``); one outside the friction cone (|Lambda_x| > mu Lambda_z) ends it
  with a ``slip`` event, ``info["at"] = "touchdown"`` (no sliding impact is modelled).
- ``slip``: |lam_x| reaches mu lam_z in stance, or a stance starts outside the cone (never
  with ``mu=inf``, the paper's ideal contact), ``info["at"] = "stance"``.
- ``fall``: the elbow or the tip reaches the ground height under it, or any point (the foot
  too, ``info["point"] = "foot"``) runs into a step's riser (``info["surface"] = "riser"``):
  the risers are no contact surfaces, only the height under each point is modelled.
- ``push``: an input impulse at the CoM at a given time (:mod:`pinhop.push`): in flight the
  free impulse; in stance the foot's contact answers through the impact law, and holds, or
  releases the foot (``info["released"]``, flight goes on), or slips (a ``slip`` event,
  ``info["at"] = "push"``).

A phase that starts on its own event surface (flight right after a lift-off, at foot height 0)
sees that surface shifted by a tiny hysteresis, so that it cannot re-trigger at once (Zeno).

Two modes:

- continuous time (``rate=None``, the accuracy reference): the controller is part of the
  right-hand side, integrated by scipy's DOP853 (explicit Runge-Kutta of order 8 with an
  order-7 dense output), ``rtol = atol = 1e-10`` by default and a step bounded by
  ``max_step`` (scipy can miss a sign change of an event function between two long steps,
  scipy#9228); events are root-found on the dense output;
- sampled data (``rate`` in Hz): the controller once per tick, its torque held in between,
  a tick-aligned fixed-step Dormand-Prince order-5 integrator (:mod:`pinhop.sim.sampled`).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from functools import partial

import numpy as np
import pinocchio as pin
from scipy.integrate import solve_ivp

from pinhop.contact.pinned import PinnedStance
from pinhop.errors import SimulationError, StateError
from pinhop.push import Push
from pinhop.robot.model import Acrobot
from pinhop.sim.events import EventFunction, TerminalEvent
from pinhop.sim.hybrid import (
    HYSTERESIS_LAM,
    HYSTERESIS_Z,
    Controller,
    check_pushes,
    check_start,
    checked_torque,
    handle_event,
    handle_push,
    record_event,
    stance_start,
    world_of,
)
from pinhop.sim.sampled import simulate_sampled
from pinhop.sim.trajectory import Event, Segment, Trajectory, constant_dense
from pinhop.world import World

__all__ = ["simulate"]


class _PhaseDynamics:
    """Right-hand side and event functions of one phase, with the controller in the loop.

    Each state (t, y) the integrator or an event function asks for is evaluated once (the
    controller's torque and the dynamics) and kept in a short memo keyed on (t, y bytes): the
    event functions at the end of a step see the state of the step's last stage, after the
    three stages of DOP853's dense output. The evaluations at step ends are also kept for the
    log (``samples``), so that logging does not call the controller again.
    """

    _MEMO = 16  # evaluations kept: more than DOP853's 12 stages + 3 dense-output stages

    def __init__(
        self,
        robot: Acrobot,
        controller: Controller,
        phase: str,
        world: World,
        stance: PinnedStance,
        data: pin.Data,
    ):
        self.robot = robot
        self.controller = controller
        self.phase = phase
        self.mu = world.mu
        self.ground = world.ground
        self.limit = robot.torque_limit
        self._stance = stance
        self._model = robot.model
        self._data = data
        self._tau = np.zeros(4)  # S tau for ABA
        self._memo: dict[tuple[float, bytes], tuple[float, bool, np.ndarray, np.ndarray]] = {}
        self.samples: dict[tuple[float, bytes], tuple[float, bool, np.ndarray, np.ndarray]] = {}
        self._heights_key: bytes | None = None
        self._heights = (0.0, 0.0)

    def torque(self, t: float, q: np.ndarray, v: np.ndarray, phase: str) -> tuple[float, bool]:
        """The controller's torque, checked and clipped: (tau, saturated)."""
        return checked_torque(self.controller, self.limit, t, q, v, phase)

    def evaluate(self, t: float, y: np.ndarray) -> tuple[float, bool, np.ndarray, np.ndarray]:
        """(tau, saturated, a, lam) at (t, y), memoised for the last few states."""
        key = (t, y.tobytes())
        memo = self._memo
        val = memo.get(key)
        if val is not None:
            return val
        q, v = y[:4], y[4:]
        if not (math.isfinite(sum(y.tolist())) or np.all(np.isfinite(y))):
            raise SimulationError(f"state became non-finite at t={t}: q={q}, v={v}")
        tau, saturated = self.torque(t, q, v, self.phase)
        if self.phase == "stance":
            dd1, dd2, lam_x, lam_z = self._stance.solve(q, v, tau)
            a, lam = np.array([0.0, 0.0, dd1, dd2]), np.array([lam_x, lam_z])
        else:
            self._tau[3] = tau
            a = pin.aba(self._model, self._data, q, v, self._tau).copy()
            lam = np.zeros(2)
        val = (tau, saturated, a, lam)
        if len(memo) >= self._MEMO:
            del memo[next(iter(memo))]
        memo[key] = val
        return val

    def mark_sample(self, t: float, y: np.ndarray) -> None:
        """Keep the evaluation at (t, y), a step end, for the log."""
        key = (t, y.tobytes())
        val = self._memo.get(key)
        if val is not None:
            self.samples[key] = val

    def sample(self, t: float, y: np.ndarray) -> tuple[float, bool, np.ndarray, np.ndarray]:
        """(tau, saturated, a, lam) for the log: a kept step end, else a new evaluation."""
        val = self.samples.get((t, y.tobytes()))
        return val if val is not None else self.evaluate(t, y)

    def rhs(self, t: float, y: np.ndarray) -> np.ndarray:
        return np.concatenate([y[4:], self.evaluate(t, y)[2]])

    def lam(self, t: float, y: np.ndarray) -> np.ndarray:
        return self.evaluate(t, y)[3]

    def heights(self, y: np.ndarray) -> tuple[float, float]:
        """Heights of the elbow and the tip above the ground under each [m], from one
        kinematics pass per configuration."""
        key = y[:4].tobytes()
        if key != self._heights_key:
            model, data, robot = self._model, self._data, self.robot
            pin.forwardKinematics(model, data, y[:4])
            elbow = pin.updateFramePlacement(model, data, robot.elbow_frame).translation
            tip = pin.updateFramePlacement(model, data, robot.tip_frame).translation
            height = self.ground.height
            self._heights = (
                float(elbow[2]) - height(float(elbow[0])),
                float(tip[2]) - height(float(tip[0])),
            )
            self._heights_key = key
        return self._heights


def _terminal(direction: float) -> Callable[[EventFunction], TerminalEvent]:
    def mark(fun: EventFunction) -> TerminalEvent:
        return TerminalEvent(fun, direction)

    return mark


def _event_functions(dyn: _PhaseDynamics, on_surface: bool) -> tuple[list[Callable], list[str]]:
    """Event functions of a phase and their kinds."""

    @_terminal(-1.0)
    def elbow_ground(t: float, y: np.ndarray) -> float:
        dyn.mark_sample(t, y)  # scipy calls the events first at each step end, with y = y(t)
        return dyn.heights(y)[0]

    @_terminal(-1.0)
    def tip_ground(t: float, y: np.ndarray) -> float:
        return dyn.heights(y)[1]

    funs: list[Callable] = [elbow_ground, tip_ground]
    kinds = ["fall:elbow", "fall:tip"]
    if dyn.phase == "flight":
        shift = HYSTERESIS_Z if on_surface else 0.0
        height = dyn.ground.height

        @_terminal(-1.0)
        def foot_ground(t: float, y: np.ndarray) -> float:
            return float(y[1]) - height(float(y[0])) + shift

        funs.append(foot_ground)
        kinds.append("touchdown")
        return funs, kinds

    shift = HYSTERESIS_LAM if on_surface else 0.0

    @_terminal(-1.0)
    def normal_force(t: float, y: np.ndarray) -> float:
        return float(dyn.lam(t, y)[1]) + shift

    funs.append(normal_force)
    kinds.append("liftoff")
    if math.isfinite(dyn.mu):
        mu = dyn.mu

        @_terminal(-1.0)
        def cone_forward(t: float, y: np.ndarray) -> float:
            lam = dyn.lam(t, y)
            return float(mu * lam[1] - lam[0])

        @_terminal(-1.0)
        def cone_backward(t: float, y: np.ndarray) -> float:
            lam = dyn.lam(t, y)
            return float(mu * lam[1] + lam[0])

        funs += [cone_forward, cone_backward]
        kinds += ["slip", "slip"]
    return funs, kinds


def simulate(
    robot: Acrobot,
    controller: Controller,
    q0: np.ndarray,
    v0: np.ndarray,
    t_end: float,
    phase: str = "stance",
    world: World | None = None,
    mu: float | None = None,
    rate: float | None = None,
    substeps: int = 1,
    hold: float | None = None,
    rtol: float = 1e-10,
    atol: float = 1e-10,
    max_step: float = 0.01,
    max_events: int = 100,
    progress: Callable[[str], None] | None = None,
    t0: float = 0.0,
    stop_after: tuple[str, ...] = (),
    pushes: Sequence[Push] = (),
) -> Trajectory:
    """Simulate the hopping acrobot from (q0, v0) in ``phase`` until t_end or a stopping event.

    Args:
        robot: the acrobot (its true Pinocchio dynamics are integrated).
        controller: object with ``torque(t, q, v, phase)``, optionally ``on_event(event)``.
        q0: initial configuration (4,); in stance the foot must be on the ground
            (z = h(x) of the world's ground).
        v0: initial velocity (4,); in stance the foot must be at rest.
        t_end: final time [s].
        phase: "stance" or "flight".
        world: the ground and the friction coefficient of every stance instant and impact;
            default ``World()``: flat ground at z = 0, mu = 1.
        mu: shorthand for ``world=World(mu=mu)`` (flat ground at z = 0); ``math.inf`` is the
            paper's ideal no-slip contact. Give world or mu, not both.
        rate: control rate [Hz]: the controller is called at the ticks k / rate (k integer)
            and its torque held in between (zero-order hold), integrated by a tick-aligned
            fixed-step Dormand-Prince 5 (:mod:`pinhop.sim.sampled`); None: continuous-time
            control integrated by DOP853.
        substeps: integrator steps per tick (sampled mode).
        hold: sampled mode, a start between two ticks: the torque [N m] held since the last
            tick (e.g. the ``tau[-1]`` of the run this one continues); None calls the
            controller at t0.
        rtol: relative tolerance of DOP853 (continuous mode).
        atol: absolute tolerance of DOP853 (continuous mode).
        max_step: largest DOP853 step [s] (bounds missed event crossings).
        max_events: cap on hybrid events; reaching it raises SimulationError (Zeno guard).
        progress: called with one line per event, e.g. ``print``.
        t0: initial time [s] (to continue a run).
        stop_after: event kinds after which the run ends once the event is handled (e.g.
            ``("touchdown",)``: the impact is applied and ``Trajectory.final`` holds the
            post-impact state, from which another run can continue).
        pushes: impulses at the CoM (:class:`pinhop.push.Push`); those with t0 <= t < t_end
            act, each a ``push`` event (in stance the foot's contact answers through the impact
            law: it holds, releases the foot, or slips).

    Returns:
        The :class:`Trajectory`; it ends at t_end, after a ``stop_after`` event, or at a slip,
        fall or inconsistent event.

    Raises:
        StateError: a bad start (phase, off the ground, non-finite), times, rate, substeps or
            hold.
        ModelError: a bad world or mu, or both given.
    """
    q = robot.check_q(q0).copy()
    v = robot.check_v(v0).copy()
    if not (math.isfinite(t0) and math.isfinite(t_end) and t_end > t0):
        expected = f"a finite time > t0={t0} [s]"
        raise StateError(
            f"t_end={t_end}, expected {expected}", name="t_end", value=t_end, expected=expected
        )
    world = world_of(world, mu)
    check_start(robot, q, v, phase, world.ground)
    if phase == "stance":
        v[:2] = 0.0
    acting = check_pushes(pushes, t0, t_end)
    if rate is None:
        if hold is not None:
            raise StateError(f"hold={hold!r} is for the sampled mode, expected rate= [Hz] too")
        return _simulate_continuous(
            robot, controller, world, q, v, float(t0), t_end, phase,
            rtol, atol, max_step, max_events, progress, stop_after, acting,
        )  # fmt: skip
    if not (isinstance(rate, (int, float)) and math.isfinite(rate) and rate > 0):
        expected = "a finite control rate > 0 [Hz] (or None)"
        raise StateError(
            f"rate={rate!r}, expected {expected}", name="rate", value=rate, expected=expected
        )
    if not (isinstance(substeps, int) and substeps >= 1):
        raise StateError(
            f"substeps={substeps!r}, expected an integer >= 1",
            name="substeps",
            value=substeps,
            expected="an integer >= 1",
        )
    if hold is not None and not (isinstance(hold, (int, float)) and math.isfinite(hold)):
        expected = "a finite torque [N m] (or None)"
        raise StateError(
            f"hold={hold!r}, expected {expected}", name="hold", value=hold, expected=expected
        )
    return simulate_sampled(
        robot, controller, world, q, v, float(t0), t_end, phase, float(rate), substeps, hold,
        max_events, progress, stop_after, acting,
    )  # fmt: skip


def _simulate_continuous(
    robot: Acrobot,
    controller: Controller,
    world: World,
    q: np.ndarray,
    v: np.ndarray,
    t: float,
    t_end: float,
    phase: str,
    rtol: float,
    atol: float,
    max_step: float,
    max_events: int,
    progress: Callable[[str], None] | None,
    stop_after: tuple[str, ...],
    pushes: list[Push],
) -> Trajectory:
    """The continuous-time run of :func:`simulate` (inputs checked there)."""
    on_event = getattr(controller, "on_event", None)
    logs: dict[str, list] = {
        k: [] for k in ("t", "q", "v", "a", "tau", "tau_saturated", "lam", "phase")
    }
    events: list[Event] = []
    segments: list[Segment] = []
    on_surface = False
    stance, data = PinnedStance(robot), robot.model.createData()
    while True:
        dyn = _PhaseDynamics(robot, controller, phase, world, stance, data)
        funs, kinds = _event_functions(dyn, on_surface)
        y0 = np.concatenate([q, v])
        kind = None
        t_stop = pushes[0].t if pushes else t_end
        if phase == "stance":
            lam_x, lam_z = dyn.lam(t, y0)
            kind = stance_start(lam_x, lam_z, world.mu, on_surface)
        if kind is None and t_stop <= t:  # a push now
            kind = "push"
        if kind is not None:
            # the ground would have to pull, or hold outside the cone, from the start: there is
            # no stance to integrate
            _log_samples(logs, dyn, np.array([t]), y0[:, None])
            segments.append(Segment(phase, t, t, constant_dense(y0)))
        else:
            sol = solve_ivp(
                dyn.rhs,
                (t, t_stop),
                y0,
                method="DOP853",
                rtol=rtol,
                atol=atol,
                max_step=max_step,
                events=funs,
                dense_output=True,
            )
            if sol.status == -1:
                raise SimulationError(
                    f"integrator failed in {phase} at t={sol.t[-1]}: {sol.message}"
                )
            hit = [(float(te[0]), k) for k, te in enumerate(sol.t_events) if te.size]
            ts, ys = sol.t, sol.y
            if hit:
                t_hit, k_hit = min(hit)
                ys_hit = sol.y_events[k_hit][0]
                ts = np.append(ts[ts < t_hit], t_hit)
                ys = np.hstack([ys[:, sol.t < t_hit], ys_hit[:, None]])
            _log_samples(logs, dyn, ts, ys)
            segments.append(Segment(phase, float(ts[0]), float(ts[-1]), sol.sol))
            if not hit:  # ran to t_end (the final state is the last sample) or to a push
                q, v = ys[:4, -1].copy(), ys[4:, -1].copy()
                if t_stop >= t_end:
                    break
                t, kind = t_stop, "push"
            else:
                t = t_hit
                q, v = ys_hit[:4].copy(), ys_hit[4:].copy()
                kind = kinds[k_hit]
        if kind == "push":
            event, next_phase = handle_push(robot, world, phase, pushes.pop(0), q, v)
        else:
            lam = dyn.lam(t, np.concatenate([q, v]))
            event, next_phase = handle_event(
                robot, world, kind, phase, t, q, v, lam,
                partial(dyn.torque, t, q, v, "flight"),
            )  # fmt: skip
        record_event(events, event, phase, next_phase, max_events, progress, on_event)
        if next_phase is None:
            break
        if next_phase == "stance":
            q[1] = world.ground.height(float(q[0]))
        if kind in ("push", "touchdown"):
            v = event.info["v_plus"].copy()
        on_surface = on_surface if next_phase == phase else True
        phase = next_phase
        if t >= t_end or event.kind in stop_after:
            break
    samples = {k: np.array(val) for k, val in logs.items()}
    samples["phase"] = np.array(logs["phase"], dtype=str)
    traj = Trajectory(samples, events, segments)
    traj.final = (phase, q.copy(), v.copy())
    return traj


def _log_samples(
    logs: dict[str, list], dyn: _PhaseDynamics, ts: np.ndarray, ys: np.ndarray
) -> None:
    for k in range(ts.size):
        tau, saturated, a, lam = dyn.sample(float(ts[k]), ys[:, k])
        logs["t"].append(float(ts[k]))
        logs["q"].append(ys[:4, k].copy())
        logs["v"].append(ys[4:, k].copy())
        logs["a"].append(a.copy())
        logs["tau"].append(tau)
        logs["tau_saturated"].append(saturated)
        logs["lam"].append(lam.copy())
        logs["phase"].append(dyn.phase)
