"""MuJoCo as the plant: a pinhop controller driving the robot of
:func:`pinhop.sim.mujoco.mjcf.write_mjcf`.

The second plant (the robustness issue: the plant is not the model) and the speed reference
(the speed issue: MuJoCo's passive real-time factor).

Closed loop (:func:`simulate_mujoco`). The controller is ticked at the times k / rate (k
integer, the first step at or after each; and at the start unless a ``hold`` torque is given,
as in pinhop's sampled mode): at each tick it reads MuJoCo's state (qpos, qvel, which are
pinhop's q and v) and its torque is held on the elbow motor until the next tick (zero-order
hold; clipped to the torque limit, as the motor's ``ctrlrange``). MuJoCo steps in between
(``mj_step``, ``timestep`` each).

Phases and events from MuJoCo's contacts. After each step the ground's force on the foot at the
state the step started from is read (:meth:`MujocoPlant.contact_force`: MuJoCo's contact force,
``mj_contactForce`` turned into world axes, taken from the constraint force on the foot's
slides): ``lam`` is the force of the ground on the robot (pinhop's convention,
:mod:`pinhop.contact`); the foot touches when that force is not zero. Debouncing: the phase
changes after ``debounce_steps`` consecutive steps that all disagree with it (4 steps = 2 ms by
default), so the chatter of a soft landing does not count as hops. The event (``touchdown`` or
``liftoff``) is dated at the first of those steps, with the state there; the samples from that
step on carry the new phase, and the controller is told the new phase (and ``on_event`` is
called) at the confirmation. While a change is pending the controller is not ticked: the torque
of its last tick is held (as across pinhop's instantaneous impact), so a flight controller does
not answer the impact's first milliseconds as a tracking error. A touchdown's ``info`` holds
``v_plus`` and ``q_plus`` (the state at the confirmation; the soft impact may still go on) and
``impulse``, the contact force integrated from the onset to the confirmation [N s]. A
``fall`` (the elbow or the tip at or below the ground) ends the run. MuJoCo has no slip event:
its friction is soft, so the foot creeps in stance; :func:`foot_creep` reports it.

Passive speed (:func:`passive_speed`): the same robot, RK4 at 1 ms, ``mj_step`` in a Python
loop, from a start state high enough above the ground that no contact can act.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING

import mujoco
import numpy as np
from scipy.interpolate import CubicHermiteSpline

from pinhop.errors import ModelError, SimulationError, StateError
from pinhop.robot.model import Acrobot
from pinhop.sim.hybrid import CONTACT_MODES, Controller, checked_torque, world_of
from pinhop.sim.mujoco.mjcf import DEFAULT_TIMESTEP, SITES, ContactOptions, MjcfOptions, write_mjcf
from pinhop.sim.trajectory import Event, Segment, Trajectory
from pinhop.world import World

__all__ = ["DEFAULT_DEBOUNCE_STEPS", "MujocoPlant", "simulate_mujoco"]

if TYPE_CHECKING:  # typing.Unpack is Python >= 3.11
    from typing_extensions import Unpack

DEFAULT_DEBOUNCE_STEPS = 4
"""Consecutive MuJoCo steps that must disagree with the phase before it changes."""
_PLANT_INTEGRATORS = ("Euler", "implicit", "implicitfast")  # data of mj_step = its start state
_GROUND_TOL = 1e-9  # [m] foot height accepted as "on the ground" at a stance start


class MujocoPlant:
    """A compiled MuJoCo model of the robot (:func:`pinhop.sim.mujoco.mjcf.write_mjcf`) and its
    data.

    Args:
        robot: the robot (the plant's parameters).
        world: the ground and mu (a number: the mu of a flat ground at z = 0).
        **mjcf: further arguments of :func:`pinhop.sim.mujoco.mjcf.write_mjcf` (timestep,
        integrator, ...).

    Attributes:
        xml: the MJCF text.
        model: the ``mujoco.MjModel``.
        data: its ``mujoco.MjData``.
        world: the world (ground and mu).
        foot_radius: radius of the foot sphere [m].
    """

    def __init__(self, robot: Acrobot, world: World | float, **mjcf: Unpack[MjcfOptions]) -> None:
        self.world = world if isinstance(world, World) else World(mu=world)
        self.xml = write_mjcf(robot, self.world, **mjcf)
        self.model = mujoco.MjModel.from_xml_string(self.xml)
        self.data = mujoco.MjData(self.model)
        elbow, tip = (
            mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_SITE, name) for name in SITES[1:]
        )
        if tip != elbow + 1:
            raise ModelError(f"MJCF sites elbow={elbow}, tip={tip}, expected consecutive ids")
        self._points = slice(elbow, tip + 1)
        self.foot_radius = float(self.model.geom("foot").size[0])

    def set_state(self, q: np.ndarray, v: np.ndarray, tau: float = 0.0) -> None:
        """Set qpos = q, qvel = v, the elbow torque, and run ``mj_forward``."""
        self.data.qpos[:] = q
        self.data.qvel[:] = v
        self.data.ctrl[0] = tau
        mujoco.mj_forward(self.model, self.data)

    def contact_force(self) -> np.ndarray:
        """Force of the ground on the robot at the foot, world (x, z) axes [N].

        The foot contact is the model's only constraint and acts on the foot body, which only
        slides along x and z: the generalized constraint forces of the two slides
        (``qfrc_constraint[:2]``) are that force in world axes, and those of the hinges are
        zero. (Equal to ``mj_contactForce`` turned from the contact frame into world axes; the
        tests check it.) After ``mj_step`` it is the force at the step's start state.
        """
        return self.data.qfrc_constraint[:2].copy()

    def fallen(self) -> str | None:
        """ "elbow" or "tip" if that point is at or below the ground under it (at the data's
        last forward pass; elbow first), else None."""
        height = self.world.ground.height
        for name, (x, _, z) in zip(SITES[1:], self.data.site_xpos[self._points], strict=True):
            if z <= height(x):
                return name
        return None


def _runs(labels: np.ndarray) -> list[tuple[int, int]]:
    """[start, stop) index ranges of equal consecutive labels."""
    edges = np.flatnonzero(labels[1:] != labels[:-1]) + 1
    bounds = [0, *edges.tolist(), len(labels)]
    return list(itertools.pairwise(bounds))


def _check_start(
    plant: MujocoPlant, robot: Acrobot, q: np.ndarray, v: np.ndarray, phase: str
) -> None:
    if phase not in CONTACT_MODES:
        raise StateError(f"phase={phase!r}, expected one of {CONTACT_MODES}")
    ground = plant.world.ground
    height = q[1] - ground.height(q[0])
    if phase == "stance":
        if not -plant.foot_radius < height <= _GROUND_TOL:
            raise StateError(
                f"stance start with the foot {height:.3g} m above the ground, expected 0 (or "
                f"pressed in by less than the foot's radius {plant.foot_radius:g} m); start in "
                "phase='flight' instead"
            )
    elif height <= -plant.foot_radius:
        raise StateError(f"flight start with the foot {-height:.3g} m below the ground")
    for name, point in zip(("elbow", "tip"), robot.points(q)[1:], strict=True):
        if point[1] < ground.height(point[0]) - _GROUND_TOL:
            raise StateError(f"start with the {name} below the ground, z={point[1]:.3g} m")


def _steps_per_tick(rate: float, timestep: float) -> int:
    if not (isinstance(rate, (int, float)) and math.isfinite(rate) and rate > 0):
        raise SimulationError(f"rate={rate!r}, expected a control rate > 0 [Hz]")
    ratio = 1.0 / (rate * timestep)
    steps = round(ratio)
    if steps < 1 or abs(ratio - steps) > 1e-9 * ratio:
        raise SimulationError(
            f"rate={rate} Hz with timestep={timestep} s gives {ratio:.6g} steps per tick, "
            "expected a whole number >= 1"
        )
    return steps


def simulate_mujoco(
    robot: Acrobot,
    controller: Controller,
    q0: np.ndarray,
    v0: np.ndarray,
    t_end: float,
    phase: str = "stance",
    world: World | None = None,
    mu: float | None = None,
    rate: float = 1000.0,
    timestep: float = DEFAULT_TIMESTEP,
    integrator: str = "implicitfast",
    debounce_steps: int = DEFAULT_DEBOUNCE_STEPS,
    stop_after: tuple[str, ...] = (),
    max_events: int = 100,
    progress: Callable[[str], None] | None = None,
    t0: float = 0.0,
    hold: float | None = None,
    pushes: Sequence[object] = (),
    **mjcf: Unpack[ContactOptions],
) -> Trajectory:
    """Run a pinhop controller on MuJoCo's plant from (q0, v0) until t_end or a stopping event.

    Args:
        robot: the plant's robot (the controller may be built on another model).
        controller: object with ``torque(t, q, v, phase)``, optionally ``on_event(event)``.
        q0: initial configuration (4,); in stance the foot on the ground, or pressed into it
            by less than the foot's radius (a state a MuJoCo run ended in: a run continues from
            ``Trajectory.final``).
        v0: initial velocity (4,).
        t_end: final time [s].
        phase: the phase at the start, "stance" or "flight".
        world: the ground and its friction coefficient (finite); default ``World()``: flat
            ground at z = 0, mu = 1.
        mu: shorthand for ``world=World(mu=mu)``. Give world or mu, not both.
        rate: control rate [Hz]; 1 / rate must be a whole number of time steps.
        timestep: MuJoCo's step [s].
        integrator: "Euler", "implicit" or "implicitfast" (their data after ``mj_step`` are of
            the step's start state, which the log pairs with that state; RK4's are not).
        debounce_steps: consecutive steps that confirm a phase change (module docstring).
        stop_after: event kinds after which the run ends (e.g. ``("touchdown",)``).
        max_events: cap on phase changes; reaching it raises SimulationError.
        progress: called with one line per event, e.g. ``print``.
        t0: initial time [s].
        hold: the torque [N m] held from t0 until the first tick (a run that continues
            another between two ticks: its ``tau[-1]``); None ticks at t0.
        pushes: pinhop's simulator input (:class:`pinhop.push.Push`); MuJoCo's plant takes
            none (a non-empty sequence raises).
        **mjcf: further arguments of :func:`pinhop.sim.mujoco.mjcf.write_mjcf` (solref, solimp,
        ...).

    Returns:
        pinhop's :class:`pinhop.sim.trajectory.Trajectory`: one sample per MuJoCo step (the state at
        the step's start with its acceleration, the held torque and MuJoCo's contact force) and
        the final state; the dense output is the cubic Hermite interpolation of the samples.
        It ends at t_end, after a ``stop_after`` event, or at a fall.
    """
    if integrator not in _PLANT_INTEGRATORS:
        raise SimulationError(f"integrator={integrator!r}, expected one of {_PLANT_INTEGRATORS}")
    if not (isinstance(debounce_steps, int) and debounce_steps >= 1):
        raise SimulationError(f"debounce_steps={debounce_steps!r}, expected an integer >= 1")
    if not (math.isfinite(t0) and math.isfinite(t_end) and t_end > t0):
        raise StateError(f"t_end={t_end}, expected a finite time > t0={t0} [s]")
    if hold is not None and not (isinstance(hold, (int, float)) and math.isfinite(hold)):
        raise StateError(f"hold={hold!r}, expected a finite torque [N m] (or None)")
    if pushes:
        raise SimulationError(
            f"pushes={list(pushes)!r}: MuJoCo's plant takes no pushes, expected none "
            "(pinhop.sim.simulate.simulate applies them)"
        )
    q = robot.check_q(q0).copy()
    v = robot.check_v(v0).copy()
    world = world_of(world, mu)
    plant = MujocoPlant(robot, world, timestep=timestep, integrator=integrator, **mjcf)
    _check_start(plant, robot, q, v, phase)
    _steps_per_tick(rate, timestep)
    model, data = plant.model, plant.data
    data.qpos[:], data.qvel[:] = q, v
    on_event = getattr(controller, "on_event", None)
    limit = robot.torque_limit
    n_steps = round((t_end - t0) / timestep)
    if n_steps < 1:
        raise StateError(f"t_end - t0 = {t_end - t0} s, expected at least one {timestep=} s")
    log = _MujocoLog(n_steps + 1, t0, timestep)
    tick = _ticks(log.t, rate, hold is None)
    events: list[Event] = []
    onset: int | None = None  # first step disagreeing with the phase
    code = CONTACT_MODES.index(phase)
    tau, saturated, fell = (0.0 if hold is None else float(hold)), False, False
    for k in range(n_steps):
        log.q[k], log.v[k] = data.qpos, data.qvel
        if tick[k] and onset is None:  # no tick while a phase change is pending
            t = log.t[k]
            tau, saturated = checked_torque(
                controller, limit, t, log.q[k].copy(), log.v[k].copy(), CONTACT_MODES[code]
            )
            data.ctrl[0] = tau
        mujoco.mj_step(model, data)
        log.record(k, data.qacc, tau, saturated, data.qfrc_constraint[:2], code)
        point = plant.fallen()
        if point is not None:
            events.append(log.event(k, "fall", {"point": point, "phase": CONTACT_MODES[code]}))
            fell = True
            break
        touching = log.lam[k, 1] > 0.0 or log.lam[k, 0] != 0.0  # (a riser pushes sideways)
        if touching == (code == _STANCE):
            onset = None
            continue
        if onset is None:
            onset = k
        if k - onset + 1 < debounce_steps:
            continue
        code = 1 - code
        log.phase[onset : k + 1] = code
        events.append(_phase_change(log, onset, k, code, data))
        onset = None
        if progress is not None:
            progress(f"t = {events[-1].t:8.4f} s  {events[-1].kind:<10s} -> {CONTACT_MODES[code]}")
        if len(events) >= max_events:
            raise SimulationError(
                f"{len(events)} phase changes by t={log.t[k]:.6f} s reached {max_events=}; "
                "the foot may be chattering on the ground"
            )
        if callable(on_event):
            on_event(events[-1])
        if events[-1].kind in stop_after:
            break
    last = k if fell else k + 1
    if not fell:  # the state the run ends in, as the last sample
        plant.set_state(data.qpos, data.qvel, tau)
        log.q[last], log.v[last] = data.qpos, data.qvel
        log.record(last, data.qacc, tau, saturated, data.qfrc_constraint[:2], code)
    return log.trajectory(last + 1, events)


_STANCE = CONTACT_MODES.index("stance")


def _ticks(t: np.ndarray, rate: float, at_start: bool) -> np.ndarray:
    """For each step start time, whether a tick k / rate fell in (previous start, this one]
    (the first: at the start if ``at_start``, else if it is on the grid)."""
    count = np.floor(t * rate + 1e-6)
    tick = np.empty(t.size, dtype=bool)
    tick[1:] = count[1:] > count[:-1]
    tick[0] = at_start or abs(t[0] * rate - round(t[0] * rate)) < 1e-6
    return tick


class _MujocoLog:
    """Preallocated samples of a MuJoCo run: the state at each step's start and its data."""

    def __init__(self, size: int, t0: float, timestep: float) -> None:
        self.timestep = timestep
        self.t = t0 + timestep * np.arange(size)
        self.q = np.empty((size, 4))
        self.v = np.empty((size, 4))
        self.a = np.empty((size, 4))
        self.tau = np.empty(size)
        self.saturated = np.zeros(size, dtype=bool)
        self.lam = np.empty((size, 2))
        self.phase = np.empty(size, dtype=np.int8)

    def record(
        self, k: int, a: np.ndarray, tau: float, saturated: bool, lam: np.ndarray, code: int
    ) -> None:
        self.a[k], self.tau[k], self.saturated[k] = a, tau, saturated
        self.lam[k], self.phase[k] = lam, code

    def event(self, k: int, kind: str, info: dict) -> Event:
        return Event(kind, float(self.t[k]), self.q[k].copy(), self.v[k].copy(), info)

    def trajectory(self, size: int, events: list[Event]) -> Trajectory:
        """pinhop's Trajectory of the first ``size`` samples (dense output: cubic Hermite
        interpolation of (q, v) with (v, a) within each phase)."""
        t = self.t[:size]
        samples = {
            "t": t,
            "q": self.q[:size],
            "v": self.v[:size],
            "a": self.a[:size],
            "tau": self.tau[:size],
            "tau_saturated": self.saturated[:size],
            "lam": self.lam[:size],
            "phase": np.array(CONTACT_MODES)[self.phase[:size]],
        }
        y = np.hstack([samples["q"], samples["v"]])
        dy = np.hstack([samples["v"], samples["a"]])
        segments = []
        for start, stop in _runs(samples["phase"]):
            end = min(stop + 1, size)  # the state is continuous: reach the next phase's start
            phase = str(samples["phase"][start])
            if end - start < 2:
                segments.append(Segment(phase, t[start], t[start], _hold(y[start])))
                continue
            spline = CubicHermiteSpline(t[start:end], y[start:end], dy[start:end], axis=0)
            segments.append(Segment(phase, t[start], t[end - 1], _transposed(spline)))
        return Trajectory(samples, events, segments)


def _phase_change(log: _MujocoLog, onset: int, k: int, code: int, data: mujoco.MjData) -> Event:
    """The event confirmed at step k, dated at its onset (module docstring)."""
    info = {
        "t_confirmed": float(log.t[k] + log.timestep),
        "q_plus": data.qpos.copy(),
        "v_plus": data.qvel.copy(),
    }
    if code == _STANCE:
        info["impulse"] = log.timestep * log.lam[onset : k + 1].sum(axis=0)
        return log.event(onset, "touchdown", info)
    return log.event(onset, "liftoff", info)


def _transposed(spline: CubicHermiteSpline) -> Callable[[np.ndarray | float], np.ndarray]:
    return lambda s: spline(s).T


def _hold(y: np.ndarray) -> Callable[[np.ndarray | float], np.ndarray]:
    return lambda s: np.repeat(y[:, None], np.size(s), axis=1)
