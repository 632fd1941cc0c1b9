"""The hybrid system's laws, shared by both integrators of :func:`pinhop.sim.simulate.simulate`.

What a run may start from, what the controller must return, when a stance cannot go on at
once, and what each event means (the next phase, or the end of the run): a lift-off is taken
only if the free foot then accelerates away from the ground; a touchdown applies the inelastic
no-slip impulse if it pushes and lies in the world's friction cone; a slip, a fall or an
inconsistent event ends the run.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from typing import Any, Protocol

import numpy as np

from pinhop.contact.laws import foot_drift, foot_jacobian, touchdown_impact
from pinhop.errors import ControllerError, ModelError, SimulationError, StateError
from pinhop.push import Push, push_response
from pinhop.robot.model import Acrobot
from pinhop.sim.trajectory import Event
from pinhop.world import Ground, World

__all__ = ["CONTACT_MODES", "Controller"]

CONTACT_MODES = ("stance", "flight")
GROUND_TOL = 1e-9  # [m] foot height accepted as "on the ground" (stance start, touchdown)
HYSTERESIS_Z = 1e-12  # [m] shift of the touchdown surface right after a lift-off
HYSTERESIS_LAM = 1e-9  # [N] shift of the lift-off surface right after a touchdown


class Controller(Protocol):
    """What the simulator needs of a controller."""

    def torque(self, t: float, q: np.ndarray, v: np.ndarray, phase: str) -> float:
        """Elbow torque [N m] at time t [s] in state (q, v) during ``phase``."""
        ...


def checked_torque(
    controller: Controller, limit: float, t: float, q: np.ndarray, v: np.ndarray, phase: str
) -> tuple[float, bool]:
    """The controller's torque, checked and clipped to +-limit [N m]: (tau, saturated)."""
    tau = controller.torque(t, q, v, phase)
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
    if abs(tau) > limit:
        return math.copysign(limit, tau), True
    return tau, False


def world_of(world: World | None, mu: float | None) -> World:
    """The world of a run: ``world``, or ``World(mu=mu)`` on flat ground, or the default."""
    if world is not None and mu is not None:
        raise ModelError(
            f"world={world!r} and mu={mu!r} both given; pass one (mu=x is shorthand for "
            "World(mu=x) on flat ground)"
        )
    if world is None:
        return World() if mu is None else World(mu=mu)
    if not isinstance(world, World):
        raise ModelError(
            f"world={world!r}, expected a pinhop.world.World",
            name="world",
            value=world,
            expected="a pinhop.world.World",
        )
    return world


def check_start(robot: Acrobot, q0: np.ndarray, v0: np.ndarray, phase: str, ground: Ground) -> None:
    """Refuse a start off the ground in stance, below it, or with the foot moving in stance."""
    if phase not in CONTACT_MODES:
        raise StateError(
            f"phase={phase!r}, expected one of {CONTACT_MODES}",
            name="phase",
            value=phase,
            expected=f"one of {CONTACT_MODES}",
        )
    points = robot.points(q0)
    h_foot = ground.height(float(q0[0]))
    if phase == "stance":
        if abs(q0[1] - h_foot) > GROUND_TOL:
            raise StateError(
                f"stance start with the foot at height z={q0[1]:.3g} m, expected the ground's "
                f"h(x={q0[0]:.3g} m) = {h_foot:.3g} m (within {GROUND_TOL:g} m); start in "
                "phase='flight' instead",
                name="q",
                value=q0,
                expected="the foot on the ground",
            )
        if np.abs(v0[:2]).max() > GROUND_TOL:
            raise StateError(
                f"stance start with foot velocity {v0[:2]}, expected (0, 0)",
                name="v",
                value=v0,
                expected="the foot at rest, v[:2] = (0, 0)",
            )
    elif q0[1] < h_foot - GROUND_TOL:
        raise StateError(
            f"flight start with the foot below the ground, z={q0[1]:.3g} m < h(x={q0[0]:.3g} "
            f"m) = {h_foot:.3g} m",
            name="q",
            value=q0,
            expected="the foot on or above the ground",
        )
    for name, point in zip(("elbow", "tip"), points[1:], strict=True):
        h = ground.height(float(point[0]))
        if point[1] < h - GROUND_TOL:
            raise StateError(
                f"start with the {name} below the ground, z={point[1]:.3g} m < h(x="
                f"{point[0]:.3g} m) = {h:.3g} m",
                name="q",
                value=q0,
                expected=f"the {name} on or above the ground",
            )


def stance_start(lam_x: float, lam_z: float, mu: float, on_surface: bool) -> str | None:
    """The event a stance meets at once under contact force (lam_x, lam_z) [N]: "liftoff" if
    the contact would need lam_z < 0, "slip" if |lam_x| > mu lam_z; None if it can go on.
    ``on_surface``: the stance began at a touchdown (the lift-off surface is shifted by the
    hysteresis, so that it does not re-trigger at once)."""
    if lam_z + (HYSTERESIS_LAM if on_surface else 0.0) < 0:
        return "liftoff"
    if abs(lam_x) > mu * lam_z:
        return "slip"
    return None


def surface(gap: float) -> str:
    """Where a point met the ground, from its height above the ground under it at the event
    [m]: the "top" of a step (gap 0), or a "riser" (the height under it jumped past it)."""
    return "top" if abs(gap) <= GROUND_TOL else "riser"


def handle_event(
    robot: Acrobot,
    world: World,
    kind: str,
    phase: str,
    t: float,
    q: np.ndarray,
    v: np.ndarray,
    lam: np.ndarray,
    flight_torque: Callable[[], tuple[float, bool]],
) -> tuple[Event, str | None]:
    """The event record and the next phase (None: the run stops).

    Args:
        robot: the plant.
        world: the ground and mu.
        kind: "liftoff", "touchdown", "slip", "fall:elbow" or "fall:tip".
        phase: the phase that meets the event.
        t: event time [s].
        q: configuration at the event.
        v: velocity at the event (before any impact).
        lam: contact force at the event [N] (zero in flight).
        flight_torque: the torque the free robot would have after a lift-off, (tau,
            saturated) [N m].
    """
    mu, ground = world.mu, world.ground
    if kind.startswith("fall"):
        point = kind.split(":")[1]
        position = robot.elbow_position(q) if point == "elbow" else robot.tip_position(q)
        gap = float(position[1]) - ground.height(float(position[0]))
        info: dict[str, Any] = {"point": point, "phase": phase, "surface": surface(gap)}
        return Event("fall", t, q, v, info), None
    if kind == "slip":
        return Event("slip", t, q, v, {"lam": lam.copy(), "mu": mu, "at": "stance"}), None
    if kind == "liftoff":
        tau, saturated = flight_torque()
        a = robot.flight_acceleration(q, v, tau)
        foot_acc = foot_jacobian(robot, q) @ a + foot_drift(robot, q, v)
        info = {"tau_flight": tau, "foot_acceleration": foot_acc, "saturated": saturated}
        if foot_acc[1] <= 0.0:
            return Event("inconsistent_liftoff", t, q, v, info), None
        return Event("liftoff", t, q, v, info), "flight"
    if surface(float(q[1]) - ground.height(float(q[0]))) == "riser":
        # the foot crossed an edge below the next step's top
        return Event("fall", t, q, v, {"point": "foot", "phase": phase, "surface": "riser"}), None
    impact = touchdown_impact(robot, q, v, mu)
    v_plus = impact.v_plus.copy()
    v_plus[:2] = 0.0  # J v+ = 0 holds to rounding: the pinned foot is at rest exactly
    info = {
        "impulse": impact.impulse,
        "v_plus": v_plus,
        "energy_loss": impact.energy_loss,
        "impulse_pulls": impact.check.pulls,
        "impulse_outside_cone": impact.check.slips,
    }
    if impact.check.pulls:
        return Event("inconsistent_touchdown", t, q, v, info), None
    if impact.check.slips:
        return Event("slip", t, q, v, {**info, "mu": mu, "at": "touchdown"}), None
    return Event("touchdown", t, q, v, info), "stance"


def record_event(
    events: list[Event],
    event: Event,
    phase: str,
    next_phase: str | None,
    max_events: int,
    progress: Callable[[str], None] | None,
    on_event: Callable[[Event], None] | None,
) -> None:
    """Append ``event``, report it, enforce the event cap, and tell the controller if the
    run goes on (``next_phase`` not None)."""
    events.append(event)
    if progress is not None:
        progress(f"t = {event.t:8.4f} s  {event.kind:<22s} {phase} -> {next_phase or 'stop'}")
    if next_phase is None:
        return
    if len(events) >= max_events:
        raise SimulationError(
            f"{len(events)} hybrid events by t={event.t:.6f} s reached max_events={max_events} "
            f"(last: {event.kind}); the motion may be chattering (Zeno)"
        )
    if callable(on_event):
        on_event(event)


def check_pushes(pushes: Sequence[Push], t0: float, t_end: float) -> list[Push]:
    """The pushes that act in [t0, t_end), in time order."""
    if not all(isinstance(p, Push) for p in pushes):
        raise StateError(
            f"pushes={pushes!r}, expected a sequence of pinhop.push.Push",
            name="pushes",
            value=pushes,
            expected="a sequence of pinhop.push.Push",
        )
    return sorted((p for p in pushes if t0 <= p.t < t_end), key=lambda p: p.t)


def handle_push(
    robot: Acrobot, world: World, phase: str, push: Push, q: np.ndarray, v: np.ndarray
) -> tuple[Event, str | None]:
    """The ``push`` event (``info["v_plus"]`` the velocity after it) and the next phase: the
    same, "flight" if the stance could not hold the foot, None after a ``slip`` (the contact
    impulse outside the cone, ``info["at"] = "push"``)."""
    response = push_response(robot, q, v, np.array(push.impulse), phase, world.mu)
    info = {
        "impulse": np.array(push.impulse),
        "contact_impulse": response.contact_impulse,
        "v_plus": response.v_plus,
        "released": response.released,
        "phase": phase,
    }
    if (
        phase == "stance"
        and not response.released
        and response.check is not None
        and response.check.slips
    ):
        return Event("slip", push.t, q, v, {**info, "mu": world.mu, "at": "push"}), None
    return Event("push", push.t, q, v, info), ("flight" if response.released else phase)
