"""The one MJCF writer: the acrobot of the URDF's parameters as a MuJoCo model.

Every MuJoCo use in pinhop (the plant of :mod:`pinhop.sim.mujoco`, the tests, the speed
benchmark) builds its model here, from the parameters that :class:`pinhop.robot.model.Acrobot` read
back from the URDF (``robot.params``), so the two simulators run the same robot.

Structure and coordinates. MuJoCo's ``qpos`` is pinhop's q = (x, z, theta1, theta2) exactly and
``qvel`` is v (DESIGN.md conventions):

- body ``foot``: slide ``x`` along (1, 0, 0), then slide ``z`` along (0, 0, 1); its origin is the
  foot point (the paper's O). It does not rotate and carries the foot sphere;
- body ``link1`` in it: hinge ``theta1`` about (0, -1, 0) at the foot (counter-clockwise in the
  x-z plane seen with z up), the link along its local +x axis;
- body ``link2`` at (l1, 0, 0) of link 1: hinge ``theta2`` about (0, -1, 0), the link along +x;
  sites ``foot``, ``elbow`` and ``tip`` mark the three points pinhop checks against the ground.

The foot. pinhop's foot is a point; MuJoCo's is a sphere of radius r (1 cm by default) fixed to
the non-rotating foot body with its centre at (0, 0, r): its lowest point is the foot point
itself. On a flat ground the contact point is then exactly pinhop's foot point, at the same
height, and since the sphere does not turn with link 1 it cannot roll, so the point foot's
no-slip contact is the sphere's no-slip contact.

Mass split. MuJoCo requires a positive mass on every moving body, so the foot body takes a small
mass ``m_f = foot_mass_fraction * m1`` from link 1, at the foot point. Link 1 keeps its total
mass, its first moment and its inertia about the foot: its own mass becomes m1 - m_f at
c1' = m1 c1 / (m1 - m_f) with inertia I1' = I1 + m1 c1^2 - (m1 - m_f) c1'^2 about its new CoM.
A point mass at the foot plus link 1 thus has the kinetic and potential energy of the URDF's
link 1 (eq. (4) unchanged: the tests compare the mass matrix and the bias with Pinocchio's to
1e-10). The foot body's rotational inertia is never excited (it only slides).

The ground is the world's (:class:`pinhop.world.World`): a plane at its height when flat; for a
ground of steps one box per flat interval, its top at that interval's height (the outer boxes
reach 1 km beyond the outer edges), so a step's riser is a box face the foot can hit, where
pinhop's point-foot model has no riser contact and calls a crossing a fall.

Contact. One explicit contact pair per ground geom and the foot sphere (every geom has ``contype
= conaffinity = 0``, so no other contact exists): ``condim = 3`` (normal and two tangential
directions) with the elliptic cone of MuJoCo's option ``cone="elliptic"`` at the world's mu.
MuJoCo's contact is soft: ``solref = (timeconst, dampratio)`` makes the penetration behave as a
mass-spring-damper of that time constant and damping ratio, ``solimp`` sets the impedance (how
much of that reference the constraint enforces) as a function of the penetration. MuJoCo's
default (0.02 s, 1) lets the robot's weight press the foot 0.1 mm in and a 10 cm drop 10 mm; the
defaults here: solref (1 ms, 4) = 2 steps of 0.5 ms (MuJoCo's least timeconst), the stiffness of
a 4 ms critically damped spring with 4 times its damping, solimp (0.99, 0.999, 1 mm, 0.5, 2), and
``impratio = 10`` (the friction rows' impedance 10 times the normal row's, MuJoCo's documented
remedy for the creep of soft friction under elliptic cones). The damping decides the gait's
touchdowns: the overdamped contact gives the pressed-in foot back at about the penetration times
its slow rate stiffness / damping, so a touchdown at 3.4 m/s with solref (2 ms, 2) (the same
stiffness, half the damping) pressed the foot 2.8 mm in and lifted it off again at 0.14 m/s
20 ms later, under a phase A that loaded the contact lightly; with (1 ms, 4) the nominal gait
runs 10 cycles (benchmarks/mujoco_gait.py). Measured on the default robot: a 10 cm drop
(1.4 m/s) presses the foot 0.65 mm in and stays down (the foot rises at most 0.015 m/s after
10 ms; 1.2 mm and 0.05 m/s at (2 ms, 2), and it bounced off at dampratio 1); standing at
theta2 = -67.8 deg the foot is 4.3 um in the ground and slides a few micrometres while the
contact first takes the weight, then less than 0.01 um in 2 s.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import TypedDict

from pinhop.errors import ModelError
from pinhop.robot.model import Acrobot, AcrobotParams
from pinhop.world import Ground, World

__all__ = [
    "DEFAULT_FOOT_RADIUS",
    "DEFAULT_IMPRATIO",
    "DEFAULT_SOLIMP",
    "DEFAULT_SOLREF",
    "DEFAULT_TIMESTEP",
    "INTEGRATORS",
    "PINOCCHIO_GRAVITY",
    "SITES",
    "ContactOptions",
    "MjcfOptions",
    "write_mjcf",
]

DEFAULT_TIMESTEP = 0.5e-3
"""MuJoCo's time step of the plant [s]."""
DEFAULT_FOOT_RADIUS = 0.01
"""Radius of the foot sphere [m]."""
DEFAULT_SOLREF = (0.001, 4.0)
"""(timeconst [s], dampratio) of the foot contact."""
DEFAULT_SOLIMP = (0.99, 0.999, 0.001, 0.5, 2.0)
"""(dmin, dmax, width [m], midpoint, power) of the foot contact's impedance."""
DEFAULT_IMPRATIO = 10.0
"""Ratio of the friction to the normal impedance of the elliptic cone."""
INTEGRATORS = ("Euler", "implicit", "implicitfast", "RK4")
"""MuJoCo integrators the writer accepts."""
PINOCCHIO_GRAVITY = 9.81
"""Gravity [m/s^2] for a model written from bare parameters (Pinocchio's default)."""
SITES = ("foot", "elbow", "tip")
"""Names of the MJCF sites at the robot's three points, in id order."""


class ContactOptions(TypedDict, total=False):
    """The foot-contact keyword arguments of :func:`write_mjcf` (its defaults where left out)."""

    foot_radius: float
    solref: Sequence[float]
    solimp: Sequence[float]
    impratio: float


class MjcfOptions(ContactOptions, total=False):
    """Every keyword argument of :func:`write_mjcf` after the robot and the world."""

    timestep: float
    integrator: str


_FOOT_MASS_FRACTION = 1e-3
_LINK_RADIUS = 0.02  # visual capsules [m]; they do not collide
_FAR = 1000.0  # [m] reach of the outer step boxes beyond the outer edges
_DEPTH = 1.0  # [m] the step boxes' bottom below the lowest step


def _positive(name: str, value: object) -> float:
    if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
        raise ModelError(f"{name}={value!r}, expected a finite value > 0")
    return float(value)


def _numbers(name: str, values: Sequence[float], size: int) -> str:
    if len(values) != size or not all(
        isinstance(x, (int, float)) and math.isfinite(x) for x in values
    ):
        raise ModelError(f"{name}={values!r}, expected {size} finite numbers")
    return " ".join(repr(float(x)) for x in values)


def _split_link1(params: AcrobotParams, fraction: float) -> tuple[float, float, float, float]:
    """(m_f, m1', c1', I1'): the foot body's mass and link 1 without it (module docstring)."""
    m_f = fraction * params.m1
    m1 = params.m1 - m_f
    c1 = params.m1 * params.c1 / m1
    inertia = params.I1 + params.m1 * params.c1**2 - m1 * c1**2
    if inertia <= 0:
        raise ModelError(
            f"foot mass fraction {fraction} leaves link 1 with inertia {inertia:.3g} kg m^2 "
            "about its CoM, expected > 0"
        )
    return m_f, m1, c1, inertia


def _ground_geoms(ground: Ground) -> list[str]:
    """The ground's geoms (``ground0``, ``ground1``, ...): one plane, or one box per step."""
    look = 'contype="0" conaffinity="0" rgba="0.8 0.8 0.8 1"'
    if not ground.edges:
        return [
            f'<geom name="ground0" type="plane" size="0 0 1" '
            f'pos="0 0 {ground.heights[0]!r}" {look}/>'
        ]
    bounds = (ground.edges[0] - _FAR, *ground.edges, ground.edges[-1] + _FAR)
    bottom = min(ground.heights) - _DEPTH
    geoms = []
    for k, height in enumerate(ground.heights):
        x0, x1 = bounds[k], bounds[k + 1]
        centre = f"{(x0 + x1) / 2!r} 0 {(height + bottom) / 2!r}"
        size = f"{(x1 - x0) / 2!r} 1.0 {(height - bottom) / 2!r}"
        geoms.append(f'<geom name="ground{k}" type="box" pos="{centre}" size="{size}" {look}/>')
    return geoms


def _world(world: World | float) -> World:
    """World as given, or a number as the mu of a flat ground at z = 0."""
    if isinstance(world, World):
        result = world
    elif isinstance(world, (int, float)) and not isinstance(world, bool):
        result = World(mu=float(world))
    else:
        raise ModelError(f"world={world!r}, expected a pinhop.world.World or a friction mu")
    if result.ideal:
        raise ModelError(
            f"World.mu={result.mu} is pinhop's ideal no-slip contact, which MuJoCo does not "
            "have; expected a finite friction coefficient"
        )
    return result


def write_mjcf(
    robot_or_params: Acrobot | AcrobotParams,
    world: World | float,
    timestep: float = DEFAULT_TIMESTEP,
    integrator: str = "implicitfast",
    foot_radius: float = DEFAULT_FOOT_RADIUS,
    solref: Sequence[float] = DEFAULT_SOLREF,
    solimp: Sequence[float] = DEFAULT_SOLIMP,
    impratio: float = DEFAULT_IMPRATIO,
) -> str:
    """The MJCF text of the acrobot in the world (structure: module docstring).

    Args:
        robot_or_params: the robot (its parameters read from the URDF and its gravity) or bare
            parameters (gravity :data:`PINOCCHIO_GRAVITY`).
        world: the ground and mu (finite: MuJoCo has no ideal contact); a number is the mu
            of a flat ground at z = 0.
        timestep: MuJoCo's time step [s].
        integrator: one of :data:`INTEGRATORS`.
        foot_radius: radius of the foot sphere [m].
        solref: (timeconst [s], dampratio) of the foot contact.
        solimp: (dmin, dmax, width [m], midpoint, power) of the foot contact.
        impratio: friction-to-normal impedance ratio of the elliptic cone.

    Returns:
        The MJCF XML, for ``mujoco.MjModel.from_xml_string``.

    Raises:
        ModelError: a parameter out of range, an infinite mu, or an unknown integrator.
    """
    if isinstance(robot_or_params, Acrobot):
        params, gravity = robot_or_params.params, robot_or_params.g
    elif isinstance(robot_or_params, AcrobotParams):
        params, gravity = robot_or_params, PINOCCHIO_GRAVITY
    else:
        kind = type(robot_or_params).__name__
        raise ModelError(f"robot_or_params of type {kind}, expected Acrobot or AcrobotParams")
    world = _world(world)
    mu = world.mu
    timestep = _positive("timestep", timestep)
    radius = _positive("foot_radius", foot_radius)
    impratio = _positive("impratio", impratio)
    if integrator not in INTEGRATORS:
        raise ModelError(f"integrator={integrator!r}, expected one of {INTEGRATORS}")
    ref = _numbers("solref", solref, 2)
    imp = _numbers("solimp", solimp, 5)
    m_f, m1, c1, inertia1 = _split_link1(params, _FOOT_MASS_FRACTION)
    p = params
    ground = "\n    ".join(_ground_geoms(world.ground))
    pairs = "\n    ".join(
        f'<pair geom1="ground{k}" geom2="foot" condim="3" friction="{mu!r} {mu!r} 0 0 0" '
        f'solref="{ref}" solimp="{imp}"/>'
        for k in range(len(world.ground.heights))
    )
    tiny = 1e-6  # inertia about the link axis [kg m^2]: no planar motion excites it (URDF ixx)
    return f"""<mujoco model="pinhop_acrobot">
  <compiler angle="radian" inertiafromgeom="false" autolimits="true"/>
  <option timestep="{timestep!r}" integrator="{integrator}" cone="elliptic"
          impratio="{impratio!r}" gravity="0 0 {-gravity!r}"/>
  <worldbody>
    {ground}
    <body name="foot">
      <joint name="x" type="slide" axis="1 0 0"/>
      <joint name="z" type="slide" axis="0 0 1"/>
      <inertial pos="0 0 0" mass="{m_f!r}" diaginertia="{tiny} {tiny} {tiny}"/>
      <geom name="foot" type="sphere" size="{radius!r}" pos="0 0 {radius!r}"
            contype="0" conaffinity="0" rgba="0.1 0.1 0.1 1"/>
      <site name="foot" pos="0 0 0"/>
      <body name="link1">
        <joint name="theta1" type="hinge" axis="0 -1 0"/>
        <inertial pos="{c1!r} 0 0" mass="{m1!r}" diaginertia="{tiny} {inertia1!r} {inertia1!r}"/>
        <geom type="capsule" fromto="0 0 0 {p.l1!r} 0 0" size="{_LINK_RADIUS}"
              contype="0" conaffinity="0" rgba="0.15 0.35 0.8 1"/>
        <body name="link2" pos="{p.l1!r} 0 0">
          <joint name="theta2" type="hinge" axis="0 -1 0"/>
          <inertial pos="{p.c2!r} 0 0" mass="{p.m2!r}" diaginertia="{tiny} {p.I2!r} {p.I2!r}"/>
          <geom type="capsule" fromto="0 0 0 {p.l2!r} 0 0" size="{_LINK_RADIUS}"
                contype="0" conaffinity="0" rgba="0.9 0.45 0.1 1"/>
          <site name="elbow" pos="0 0 0"/>
          <site name="tip" pos="{p.l2!r} 0 0"/>
        </body>
      </body>
    </body>
  </worldbody>
  <contact>
    {pairs}
  </contact>
  <actuator>
    <motor name="elbow" joint="theta2" gear="1" ctrlrange="{-p.torque_limit!r} {p.torque_limit!r}"/>
  </actuator>
</mujoco>
"""
