"""The gait family (issue 10, item 6): what planned cycles over a range of step and speed
commands cost and how close to the friction cone they run, and its figure.

Every quantity is the plan's, on its interpolant (:meth:`GaitPlan.state`, :meth:`GaitPlan.torque`)
sampled ``per_interval`` points per collocation interval (default the planner's dense check),
with Pinocchio's contact force and impact (:mod:`pinhop.contact`), not the optimiser's model;
the normal-force and clearance margins are the plan's dense margins
(:func:`pinhop.plan.check_plan`), not the knots'.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import asdict, dataclass

import numpy as np
from matplotlib.figure import Figure

from pinhop.contact.laws import touchdown_impact
from pinhop.contact.pinned import PinnedStance
from pinhop.errors import PlanningError
from pinhop.plan import GaitPlan, check_plan
from pinhop.plan.dense import sample_times

__all__ = ["FamilyPoint", "family_figure", "family_point"]


@dataclass(frozen=True)
class FamilyPoint:
    """One planned command of the family.

    Attributes:
        step: commanded step per cycle [m]; speed: commanded average speed [m/s] (None: free).
        mu: the planner's friction coefficient.
        cycle_time, flight_time: [s].
        peak_torque: largest |tau| [N m]; peak_power: largest |tau theta2dot| at the elbow [W].
        energy: motor energy of one cycle, int |tau theta2dot| dt [J]; energy_per_metre: energy
            / |step| [J/m] (nan in place).
        friction_margin: the smallest 1 - |lam_x| / (mu lam_z) over the stance and the
            touchdown impulse (0: on the cone; the planner keeps 1 - friction_margin).
        normal_force_margin: the smallest lam_z - lam_min over the stance, lam_min the
            plan's (its normal-force margin included) [N].
        clearance_margin: the smallest height of elbow and tip above the plan's clearance [m].
    """

    step: float
    speed: float | None
    mu: float
    cycle_time: float
    flight_time: float
    peak_torque: float
    peak_power: float
    energy: float
    energy_per_metre: float
    friction_margin: float
    normal_force_margin: float
    clearance_margin: float

    def to_json(self) -> dict[str, float | None]:
        return asdict(self)


def family_point(plan: GaitPlan, per_interval: int | None = None) -> FamilyPoint:
    """The family's quantities of one plan (module docstring); ``per_interval`` samples per
    interval, default the plan's dense check's."""
    per_interval = plan.settings.dense_check if per_interval is None else per_interval
    if per_interval < 2:
        raise PlanningError(f"per_interval={per_interval!r}, expected an integer >= 2")
    robot, mu = plan.robot, plan.command.mu
    stance = PinnedStance(robot)
    peak_torque = peak_power = energy = 0.0
    ratio = 0.0
    for name in ("B", "F", "A"):
        t = sample_times(plan, name, per_interval)
        x = plan.state(name, t)
        u = np.asarray(plan.torque(name, t), dtype=float)
        power = np.abs(u * x[:, 3])
        peak_torque = max(peak_torque, float(np.abs(u).max()))
        peak_power = max(peak_power, float(power.max()))
        energy += float(np.sum(0.5 * (power[1:] + power[:-1]) * np.diff(t)))
        if name == "F":
            continue
        for xk, uk in zip(x, u, strict=True):
            q = np.array([0.0, 0.0, xk[0], xk[1]])
            v = np.array([0.0, 0.0, xk[2], xk[3]])
            lam = stance.dynamics(q, v, float(uk)).lam
            ratio = max(ratio, abs(lam[0]) / lam[1])
    q_td, v_td = plan.touchdown_state()
    impulse = touchdown_impact(robot, q_td, v_td, mu).impulse
    ratio = max(ratio, abs(impulse[0]) / impulse[1])
    # the rest holds tau_hold at theta2dot = 0: no motor energy, |tau_hold| counts as a torque
    peak_torque = max(peak_torque, abs(plan.tau_hold))
    step = plan.command.step
    dense = check_plan(plan, per_interval)
    return FamilyPoint(
        step=step,
        speed=plan.command.speed,
        mu=mu,
        cycle_time=sum(plan.durations.values()),
        flight_time=plan.durations["F"],
        peak_torque=peak_torque,
        peak_power=peak_power,
        energy=energy,
        energy_per_metre=energy / abs(step) if step != 0 else math.nan,
        friction_margin=1.0 - ratio / mu,
        normal_force_margin=dense.normal_force,
        clearance_margin=dense.clearance,
    )


_PANELS = (
    ("cycle_time", "cycle time [s]"),
    ("flight_time", "flight time [s]"),
    ("peak_torque", "peak elbow torque [N m]"),
    ("peak_power", "peak elbow power [W]"),
    ("energy_per_metre", "motor energy per metre [J/m]"),
    ("friction_margin", "smallest friction margin 1 - |λx|/(μ λz)"),
    ("normal_force_margin", "smallest λz - λmin (dense) [N]"),
    ("clearance_margin", "smallest clearance margin (dense) [m]"),
)


def family_figure(
    points: Sequence[FamilyPoint], infeasible: Sequence[tuple[float, float | None]] = ()
) -> Figure:
    """Eight panels over the commanded step, one colour per commanded speed (free cycle time:
    squares); the ``infeasible`` (step, speed) commands are crosses at their commanded cycle
    time in the first panel."""
    if not points:
        raise PlanningError("points=[], expected at least one planned command")
    figure = Figure(figsize=(17.0, 7.5), layout="constrained")
    axes = figure.subplots(2, 4).ravel()
    speeds = {p.speed for p in points} | {speed for _, speed in infeasible}
    order = sorted(speeds, key=lambda s: (s is None, abs(s or 0.0)))
    colours = {speed: f"C{k}" for k, speed in enumerate(order)}
    for ax, (key, label) in zip(axes, _PANELS, strict=True):
        for speed in order:
            group = sorted((p for p in points if p.speed == speed), key=lambda p: p.step)
            if not group:
                continue
            name = "free cycle time" if speed is None else f"{speed:g} m/s"
            ax.plot(
                [p.step for p in group],
                [getattr(p, key) for p in group],
                "s" if speed is None else "o-",
                color=colours[speed],
                label=name,
            )
        ax.set_xlabel("commanded step [m]")
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    for step, speed in infeasible:
        if speed is not None:
            axes[0].plot(step, step / speed, "x", color=colours[speed], ms=9, mew=2)
    axes[0].legend(title="commanded speed", fontsize=8)
    mu = ", ".join(f"{m:g}" for m in sorted({p.mu for p in points}))
    figure.suptitle(f"The gait family as planned (μ = {mu}); crosses: commands without a cycle")
    return figure
