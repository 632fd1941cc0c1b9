"""Hybrid simulator: stance <-> flight on physical events, with the touchdown impact.

The simulator integrates the true Pinocchio dynamics, never a controller's own model, in the
world the caller sets up (:class:`pinhop.world.World`: the ground's height profile and one
friction coefficient mu, 1 by default, for every stance instant and every impact):

- stance: the foot pinned, eq. (6), through :class:`pinhop.contact.PinnedStance` (the fixed-base
  acrobot from Pinocchio's crba and nle; equal to :func:`pinhop.contact.stance_dynamics`, the
  general KKT route, to rounding);
- flight: the free robot, eq. (4), through Pinocchio's ABA.

Events, each located by root finding on the dense output of the integrator:

- ``liftoff``: lam_z reaches 0 from above. Taken only if consistent: with the controller's
  flight torque at that state the free foot must accelerate away from the ground (DESIGN.md,
  Findings); otherwise an ``inconsistent_liftoff`` event ends the run.
- ``touchdown``: the foot reaches the ground height under it while descending; the inelastic
  no-slip impact :func:`pinhop.contact.touchdown_impact` maps the velocity, the foot is placed
  on the ground (z = h(x)), and stance begins. An impulse that would pull ends the run
  (``inconsistent_touchdown``); one outside the friction cone (|Lambda_x| > mu Lambda_z) ends it
  with a ``slip`` event, ``info["at"] = "touchdown"`` (no sliding impact is modelled).
- ``slip``: |lam_x| reaches mu lam_z in stance (never with ``mu=inf``, the paper's ideal
  contact), ``info["at"] = "stance"``.
- ``fall``: the elbow or the tip reaches the ground height under it, or any point (the foot
  too, ``info["point"] = "foot"``) runs into a step's riser (``info["surface"] = "riser"``):
  the risers are no contact surfaces, only the height under each point is modelled.

A phase that starts on its own event surface (flight right after a lift-off, at foot height 0)
sees that surface shifted by a tiny hysteresis, so that it cannot re-trigger at once (Zeno).

Integrator: scipy's DOP853 (explicit Runge-Kutta of order 8 with an order-7 dense output),
``rtol = atol = 1e-10`` by default and a step bounded by ``max_step`` (scipy can miss a sign
change of an event function between two long steps, scipy#9228).
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Protocol

import numpy as np
import pinocchio as pin
from scipy.integrate import solve_ivp
from scipy.interpolate import CubicHermiteSpline

from pinhop.contact import PinnedStance, foot_drift, foot_jacobian, touchdown_impact
from pinhop.errors import ControllerError, ModelError, SimulationError, StateError
from pinhop.model import Acrobot
from pinhop.world import Ground, World

__all__ = ["PHASES", "Controller", "Event", "Trajectory", "simulate"]

PHASES = ("stance", "flight")
_GROUND_TOL = 1e-9  # [m] foot height accepted as "on the ground" (stance start, touchdown)
_HYSTERESIS_Z = 1e-12  # [m] shift of the touchdown surface right after a lift-off
_HYSTERESIS_LAM = 1e-9  # [N] shift of the lift-off surface right after a touchdown


class Controller(Protocol):
    """What the simulator needs of a controller."""

    def torque(self, t: float, q: np.ndarray, v: np.ndarray, phase: str) -> float:
        """Elbow torque [N m] at time t [s] in state (q, v) during ``phase``."""
        ...


@dataclass
class Event:
    """A hybrid event.

    Attributes:
        kind: "liftoff", "touchdown", "slip", "fall", "inconsistent_liftoff" or
            "inconsistent_touchdown".
        t: time [s].
        q: configuration at the event.
        v: velocity at the event (before the impact, for a touchdown).
        info: details (impulse, post-impact velocity, foot acceleration, which point fell ...).
    """

    kind: str
    t: float
    q: np.ndarray
    v: np.ndarray
    info: dict[str, Any] = field(default_factory=dict)

    def to_json(self) -> dict[str, Any]:
        def plain(x: Any) -> Any:
            if isinstance(x, np.ndarray):
                return x.tolist()
            if isinstance(x, (np.floating, np.integer, np.bool_)):
                return x.item()
            return x

        return {
            "kind": self.kind,
            "t": self.t,
            "q": self.q.tolist(),
            "v": self.v.tolist(),
            "info": {k: plain(val) for k, val in self.info.items()},
        }

    @classmethod
    def from_json(cls, d: dict[str, Any]) -> Event:
        return cls(d["kind"], float(d["t"]), np.array(d["q"]), np.array(d["v"]), d["info"])


@dataclass
class _Segment:
    """One continuous phase: [t0, t1] and its dense output y(t) = (q, v)."""

    phase: str
    t0: float
    t1: float
    dense: Callable[[np.ndarray | float], np.ndarray]


class Trajectory:
    """The log of a hybrid simulation.

    Attributes:
        t: sample times (N,) [s] (the integrator's accepted steps and the event times; an
            event time appears twice, as the last sample of one phase and the first of the
            next, e.g. before and after a touchdown impact).
        q: configurations (N, 4).
        v: velocities (N, 4).
        a: accelerations (N, 4).
        tau: applied (clipped) elbow torque (N,) [N m].
        tau_saturated: True where the controller's torque exceeded the limit and was clipped.
        lam: contact force of the ground on the robot (N, 2) [N], zero in flight.
        phase: "stance" or "flight" for each sample (N,).
        events: the hybrid events in time order.
    """

    def __init__(
        self, samples: dict[str, np.ndarray], events: list[Event], segments: list[_Segment]
    ):
        self.t = samples["t"]
        self.q = samples["q"]
        self.v = samples["v"]
        self.a = samples["a"]
        self.tau = samples["tau"]
        self.tau_saturated = samples["tau_saturated"]
        self.lam = samples["lam"]
        self.phase = samples["phase"]
        self.events = events
        self._segments = segments
        self.final: tuple[str, np.ndarray, np.ndarray] = (
            str(self.phase[-1]),
            self.q[-1].copy(),
            self.v[-1].copy(),
        )
        """(phase, q, v) from which the motion goes on (after the impact, for a touchdown)."""

    @classmethod
    def concatenate(cls, parts: list[Trajectory]) -> Trajectory:
        """One trajectory of consecutive runs (each starting where the previous one ended)."""
        if not parts:
            raise ValueError("no trajectories to concatenate")
        names = ("t", "q", "v", "a", "tau", "tau_saturated", "lam", "phase")
        samples = {n: np.concatenate([getattr(p, n) for p in parts]) for n in names}
        events = [e for p in parts for e in p.events]
        segments = [s for p in parts for s in p._segments]
        whole = cls(samples, events, segments)
        whole.final = parts[-1].final
        return whole

    @property
    def t_end(self) -> float:
        return float(self.t[-1])

    def events_of(self, kind: str) -> list[Event]:
        """The events of one kind, in time order."""
        return [e for e in self.events if e.kind == kind]

    def segments(self) -> list[tuple[str, float, float]]:
        """The continuous phases as (phase, t0, t1)."""
        return [(s.phase, s.t0, s.t1) for s in self._segments]

    def sample(self, t: float | np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(q, v) at time(s) t from the dense output (right-continuous at events)."""
        ts = np.atleast_1d(np.asarray(t, dtype=float))
        if ts.min() < self.t[0] - 1e-12 or ts.max() > self.t[-1] + 1e-12:
            raise ValueError(f"t in [{ts.min()}, {ts.max()}] outside [{self.t[0]}, {self.t[-1]}]")
        starts = np.array([s.t0 for s in self._segments])
        index = np.clip(np.searchsorted(starts, ts, side="right") - 1, 0, len(starts) - 1)
        y = np.empty((ts.size, 8))
        for k in np.unique(index):
            mask = index == k
            y[mask] = np.asarray(self._segments[k].dense(ts[mask])).T
        if np.ndim(t) == 0:
            return y[0, :4], y[0, 4:]
        return y[:, :4], y[:, 4:]

    def save(self, path: str | Path) -> None:
        """Write the log to a ``.npz`` file (events and phases as JSON)."""
        np.savez_compressed(
            path,
            t=self.t,
            q=self.q,
            v=self.v,
            a=self.a,
            tau=self.tau,
            tau_saturated=self.tau_saturated,
            lam=self.lam,
            phase=np.array(self.phase, dtype=str),
            events=json.dumps([e.to_json() for e in self.events]),
            segments=json.dumps([(s.phase, s.t0, s.t1) for s in self._segments]),
        )

    @classmethod
    def load(cls, path: str | Path) -> Trajectory:
        """Read a log written by :meth:`save`; its dense output is rebuilt as cubic Hermite
        interpolation of the samples (q with v, v with a) within each phase."""
        with np.load(path) as f:
            samples = {k: f[k] for k in ("t", "q", "v", "a", "tau", "tau_saturated", "lam")}
            samples["phase"] = f["phase"].astype(str)
            events = [Event.from_json(e) for e in json.loads(str(f["events"]))]
            bounds = json.loads(str(f["segments"]))
        segments = []
        for phase, t0, t1 in bounds:
            mask = (samples["t"] >= t0) & (samples["t"] <= t1) & (samples["phase"] == phase)
            ts = samples["t"][mask]
            y = np.hstack([samples["q"][mask], samples["v"][mask]])
            dy = np.hstack([samples["v"][mask], samples["a"][mask]])
            if ts.size < 2:  # a phase of zero duration (e.g. a stance that could not start)
                segments.append(_Segment(phase, t0, t1, _constant(y[0])))
                continue
            spline = CubicHermiteSpline(ts, y, dy, axis=0)
            segments.append(_Segment(phase, t0, t1, lambda s, f=spline: f(s).T))
        return cls(samples, events, segments)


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
        tau = self.controller.torque(t, q, v, phase)
        try:
            tau = float(tau)
        except (TypeError, ValueError):
            raise ControllerError(
                f"controller returned {tau!r} at t={t}, expected a float torque"
            ) from None
        if not math.isfinite(tau):
            raise ControllerError(
                f"controller returned tau={tau} at t={t:.6f} s in {phase}, q={q}, v={v}; "
                "expected a finite torque [N m]"
            )
        if abs(tau) > self.limit:
            return math.copysign(self.limit, tau), True
        return tau, False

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


def _terminal(direction: float) -> Callable[[Callable], Callable]:
    def mark(fun: Callable) -> Callable:
        fun.terminal = True
        fun.direction = direction
        return fun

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
        shift = _HYSTERESIS_Z if on_surface else 0.0
        height = dyn.ground.height

        @_terminal(-1.0)
        def foot_ground(t: float, y: np.ndarray) -> float:
            return float(y[1]) - height(float(y[0])) + shift

        funs.append(foot_ground)
        kinds.append("touchdown")
        return funs, kinds

    shift = _HYSTERESIS_LAM if on_surface else 0.0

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


def _world(world: World | None, mu: float | None) -> World:
    """The world of a run: ``world``, or ``World(mu=mu)`` on flat ground, or the default."""
    if world is not None and mu is not None:
        raise ModelError(
            f"world={world!r} and mu={mu!r} both given; pass one (mu=x is shorthand for "
            "World(mu=x) on flat ground)"
        )
    if world is None:
        return World() if mu is None else World(mu=mu)
    if not isinstance(world, World):
        raise ModelError(f"world={world!r}, expected a pinhop.world.World")
    return world


def _check_start(
    robot: Acrobot, q0: np.ndarray, v0: np.ndarray, phase: str, ground: Ground
) -> None:
    if phase not in PHASES:
        raise StateError(f"phase={phase!r}, expected one of {PHASES}")
    points = robot.points(q0)
    h_foot = ground.height(float(q0[0]))
    if phase == "stance":
        if abs(q0[1] - h_foot) > _GROUND_TOL:
            raise StateError(
                f"stance start with the foot at height z={q0[1]:.3g} m, expected the ground's "
                f"h(x={q0[0]:.3g} m) = {h_foot:.3g} m (within {_GROUND_TOL:g} m); start in "
                "phase='flight' instead"
            )
        if np.abs(v0[:2]).max() > _GROUND_TOL:
            raise StateError(f"stance start with foot velocity {v0[:2]}, expected (0, 0)")
    elif q0[1] < h_foot - _GROUND_TOL:
        raise StateError(
            f"flight start with the foot below the ground, z={q0[1]:.3g} m < h(x={q0[0]:.3g} "
            f"m) = {h_foot:.3g} m"
        )
    for name, point in zip(("elbow", "tip"), points[1:], strict=True):
        h = ground.height(float(point[0]))
        if point[1] < h - _GROUND_TOL:
            raise StateError(
                f"start with the {name} below the ground, z={point[1]:.3g} m < h(x="
                f"{point[0]:.3g} m) = {h:.3g} m"
            )


def simulate(
    robot: Acrobot,
    controller: Controller,
    q0: np.ndarray,
    v0: np.ndarray,
    t_end: float,
    phase: str = "stance",
    world: World | None = None,
    mu: float | None = None,
    rtol: float = 1e-10,
    atol: float = 1e-10,
    max_step: float = 0.01,
    max_events: int = 100,
    progress: Callable[[str], None] | None = None,
    t0: float = 0.0,
    stop_after: tuple[str, ...] = (),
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
        rtol: relative tolerance of DOP853.
        atol: absolute tolerance of DOP853.
        max_step: largest step [s] (bounds missed event crossings).
        max_events: cap on hybrid events; reaching it raises SimulationError (Zeno guard).
        progress: called with one line per event, e.g. ``print``.
        t0: initial time [s] (to continue a run).
        stop_after: event kinds after which the run ends once the event is handled (e.g.
            ``("touchdown",)``: the impact is applied and ``Trajectory.final`` holds the
            post-impact state, from which another run can continue).

    Returns:
        The :class:`Trajectory`; it ends at t_end, after a ``stop_after`` event, or at a slip,
        fall or inconsistent event.

    Raises:
        StateError: a bad start (phase, off the ground, non-finite) or times.
        ModelError: a bad world or mu, or both given.
    """
    q = robot.check_q(q0).copy()
    v = robot.check_v(v0).copy()
    if not (math.isfinite(t0) and math.isfinite(t_end) and t_end > t0):
        raise StateError(f"t_end={t_end}, expected a finite time > t0={t0} [s]")
    world = _world(world, mu)
    _check_start(robot, q, v, phase, world.ground)
    if phase == "stance":
        v[:2] = 0.0
    on_event = getattr(controller, "on_event", None)
    logs: dict[str, list] = {
        k: [] for k in ("t", "q", "v", "a", "tau", "tau_saturated", "lam", "phase")
    }
    events: list[Event] = []
    segments: list[_Segment] = []
    t, on_surface = float(t0), False
    stance, data = PinnedStance(robot), robot.model.createData()
    while True:
        dyn = _PhaseDynamics(robot, controller, phase, world, stance, data)
        funs, kinds = _event_functions(dyn, on_surface)
        y0 = np.concatenate([q, v])
        kind = _stance_start(dyn, t, y0, on_surface) if phase == "stance" else None
        if kind is not None:
            # the ground would have to pull, or hold outside the cone, from the start: there is
            # no stance to integrate
            _log_samples(logs, dyn, np.array([t]), y0[:, None])
            segments.append(_Segment(phase, t, t, _constant(y0)))
        else:
            sol = solve_ivp(
                dyn.rhs,
                (t, t_end),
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
            segments.append(_Segment(phase, float(ts[0]), float(ts[-1]), sol.sol))
            if not hit:  # ran to t_end: the final state is the last sample
                q, v = ys[:4, -1].copy(), ys[4:, -1].copy()
                break
            t = t_hit
            q, v = ys_hit[:4].copy(), ys_hit[4:].copy()
            kind = kinds[k_hit]
        event, next_phase = _handle_event(robot, dyn, kind, t, q, v)
        events.append(event)
        if progress is not None:
            progress(f"t = {t:8.4f} s  {event.kind:<22s} {phase} -> {next_phase or 'stop'}")
        if next_phase is None:
            break
        if len(events) >= max_events:
            raise SimulationError(
                f"{len(events)} hybrid events by t={t:.6f} s reached max_events={max_events} "
                f"(last: {event.kind}); the motion may be chattering (Zeno)"
            )
        if callable(on_event):
            on_event(event)
        if next_phase == "stance":
            q[1], v = world.ground.height(float(q[0])), event.info["v_plus"].copy()
        phase, on_surface = next_phase, True
        if t >= t_end or event.kind in stop_after:
            break
    samples = {k: np.array(val) for k, val in logs.items()}
    samples["phase"] = np.array(logs["phase"], dtype=str)
    traj = Trajectory(samples, events, segments)
    traj.final = (phase, q.copy(), v.copy())
    return traj


def _stance_start(dyn: _PhaseDynamics, t: float, y: np.ndarray, on_surface: bool) -> str | None:
    """The event a stance starting at (t, y) meets at once: "liftoff" if the contact would
    need lam_z < 0, "slip" if |lam_x| > mu lam_z; None if the stance can be integrated."""
    lam_x, lam_z = dyn.lam(t, y)
    if lam_z + (_HYSTERESIS_LAM if on_surface else 0.0) < 0:
        return "liftoff"
    if abs(lam_x) > dyn.mu * lam_z:
        return "slip"
    return None


def _constant(y: np.ndarray) -> Callable[[np.ndarray | float], np.ndarray]:
    """Dense output of a phase of zero duration: y at any time."""
    return lambda s: np.repeat(y[:, None], np.size(s), axis=1)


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


def _handle_event(
    robot: Acrobot,
    dyn: _PhaseDynamics,
    kind: str,
    t: float,
    q: np.ndarray,
    v: np.ndarray,
) -> tuple[Event, str | None]:
    """The event record and the next phase (None: the run stops)."""
    mu = dyn.mu
    if kind.startswith("fall"):
        point = kind.split(":")[1]
        gap = dyn.heights(np.concatenate([q, v]))[0 if point == "elbow" else 1]
        info = {"point": point, "phase": dyn.phase, "surface": _surface(gap)}
        return Event("fall", t, q, v, info), None
    if kind == "slip":
        lam = dyn.lam(t, np.concatenate([q, v]))
        return Event("slip", t, q, v, {"lam": lam, "mu": mu, "at": "stance"}), None
    if kind == "liftoff":
        tau, saturated = dyn.torque(t, q, v, "flight")
        a = robot.flight_acceleration(q, v, tau)
        foot_acc = foot_jacobian(robot, q) @ a + foot_drift(robot, q, v)
        info = {"tau_flight": tau, "foot_acceleration": foot_acc, "saturated": saturated}
        if foot_acc[1] <= 0.0:
            return Event("inconsistent_liftoff", t, q, v, info), None
        return Event("liftoff", t, q, v, info), "flight"
    gap = float(q[1]) - dyn.ground.height(float(q[0]))
    if _surface(gap) == "riser":  # the foot crossed an edge below the next step's top
        return Event(
            "fall", t, q, v, {"point": "foot", "phase": dyn.phase, "surface": "riser"}
        ), None
    impact = touchdown_impact(robot, q, v, mu)
    info = {
        "impulse": impact.impulse,
        "v_plus": impact.v_plus,
        "energy_loss": impact.energy_loss,
        "impulse_pulls": impact.check.pulls,
        "impulse_outside_cone": impact.check.slips,
    }
    if impact.check.pulls:
        return Event("inconsistent_touchdown", t, q, v, info), None
    if impact.check.slips:
        return Event("slip", t, q, v, {**info, "mu": mu, "at": "touchdown"}), None
    return Event("touchdown", t, q, v, info), "stance"


def _surface(gap: float) -> str:
    """Where a point met the ground, from its height above the ground under it at the event
    [m]: "top" of a step (gap 0), or a "riser" (the height under it jumped past it)."""
    return "top" if abs(gap) <= _GROUND_TOL else "riser"
