"""Cost of one dynamics evaluation and of one simulated second, open and closed loop.

Run: ``python benchmarks/simulate.py``. Prints median wall times on this machine (one core):

- one evaluation of the flight dynamics (ABA) and of the stance dynamics, by the general route
  (``stance_dynamics``, the tests' reference) and by the simulator's fast path
  (``PinnedStance``);
- one right-hand side evaluation of the simulator in each phase (controller, dynamics, memo);
- the real-time factor (simulated s per wall s) of passive flight and stance, of a PD flight
  controller and of the phase-A closed loop (the stance QP), each in the continuous-time mode
  (DOP853, rtol = atol = 1e-10, the tests' setting; the controller at every evaluation) and
  sampled at 1 kHz (the controller once per tick, fixed-step DP5), with the controller calls
  per simulated second;
- a profile (cProfile, by own time) of the 1 kHz phase-A closed loop.
"""

from __future__ import annotations

import cProfile
import io
import math
import pstats
import time

import numpy as np
from timing import median_us

from pinhop import load_acrobot, stance_dynamics
from pinhop.contact.laws import touchdown_impact
from pinhop.contact.pinned import PinnedStance
from pinhop.paper.phase_a.controller import PhaseAController, pre_impact_state
from pinhop.sim.simulate import _PhaseDynamics, simulate
from pinhop.world import World


class Passive:
    def torque(self, t: float, q: np.ndarray, v: np.ndarray, phase: str) -> float:
        return 0.0


class Counting:
    """Counts the controller calls of the wrapped controller (one per evaluated state)."""

    def __init__(self, inner) -> None:
        self.inner, self.calls = inner, 0
        self.on_event = getattr(inner, "on_event", None)

    def torque(self, t: float, q: np.ndarray, v: np.ndarray, phase: str) -> float:
        self.calls += 1
        return self.inner.torque(t, q, v, phase)


class FlightPD:
    """A PD on theta2 in flight (a cheap closed loop)."""

    def torque(self, t: float, q: np.ndarray, v: np.ndarray, phase: str) -> float:
        return -30.0 * (q[3] - 0.6) - 2.0 * v[3]


def real_time_factor(name: str, robot, make_controller, q0, v0, phase, t_end, **kwargs) -> None:
    """Both modes of one run: continuous (DOP853) and sampled at 1 kHz."""
    for mode, extra in (("continuous", {}), ("1 kHz", {"rate": 1000.0})):
        walls = []
        for _ in range(3):
            controller = Counting(make_controller())
            start = time.perf_counter()
            traj = simulate(robot, controller, q0, v0, t_end, phase=phase, **kwargs, **extra)
            walls.append(time.perf_counter() - start)
        simulated = traj.t_end - traj.t[0]
        wall = float(np.median(walls)) / simulated
        print(
            f"{name + ', ' + mode:<48s}{wall * 1e3:7.1f} ms per simulated s, real-time factor "
            f"{1 / wall:6.1f} ({traj.t.size / simulated:.0f} steps/s, "
            f"{controller.calls / simulated:.0f} controller calls/s)"
        )


def profile(robot, make_controller, q0, v0, phase, t_end, **kwargs) -> None:
    """The top of a cProfile (own time) of one sampled run."""
    controller = make_controller()
    profiler = cProfile.Profile()
    profiler.enable()
    simulate(robot, controller, q0, v0, t_end, phase=phase, rate=1000.0, **kwargs)
    profiler.disable()
    out = io.StringIO()
    pstats.Stats(profiler, stream=out).sort_stats("tottime").print_stats(14)
    lines = [line for line in out.getvalue().splitlines() if line.strip()]
    start = next(i for i, line in enumerate(lines) if "ncalls" in line)
    print("\n".join(lines[start - 2 :]))


def main() -> None:
    robot = load_acrobot()
    q = np.array([0.0, 0.0, 1.2, 0.7])
    v = np.array([0.0, 0.0, 0.8, -0.4])
    pinned = PinnedStance(robot)
    single = {
        "flight dynamics (Acrobot.flight_acceleration)": lambda: robot.flight_acceleration(
            q, v, 1.0
        ),
        "stance dynamics, general (stance_dynamics)": lambda: stance_dynamics(robot, q, v, 1.0),
        "stance dynamics, fast (PinnedStance.solve)": lambda: pinned.solve(q, v, 1.0),
    }
    for name, fun in single.items():
        print(f"{name:<46s}{median_us(fun):7.1f} us")
    y = np.concatenate([q, v])
    data = robot.model.createData()
    for phase in ("flight", "stance"):
        dyn = _PhaseDynamics(robot, Passive(), phase, World(), pinned, data)  # continuous mode
        clock = iter(range(10**9))  # a new time each call: no memo hits
        rhs_us = median_us(lambda dyn=dyn, clock=clock: dyn.rhs(float(next(clock)), y))
        print(f"{'simulator right-hand side, ' + phase:<46s}{rhs_us:7.1f} us")

    real_time_factor(
        "passive flight (ballistic, rotating)",
        robot,
        Passive,
        np.array([0.0, 2.0, 1.0, 0.5]),
        np.array([1, 3, 2, -1.0]),
        "flight",
        1.0,
    )
    real_time_factor(
        "passive stance (swing)",
        robot,
        Passive,
        np.array([0.0, 0.0, math.pi / 3, 2.0]),
        np.zeros(4),
        "stance",
        0.35,
        mu=math.inf,
    )
    descent = math.radians(-40.0)
    theta_td = (math.radians(120.0), math.radians(30.0))
    q_td, v_minus = pre_impact_state(
        robot, theta_td, (2.5 * math.cos(descent), 2.5 * math.sin(descent)), -3.0
    )
    v_plus = touchdown_impact(robot, q_td, v_minus, 1.0).v_plus

    def phase_a() -> PhaseAController:  # planned here, outside the timed run
        controller = PhaseAController(robot, theta2_target=math.radians(112.0))
        controller.start(0.0, q_td, v_plus)
        return controller

    real_time_factor(
        "PD flight",
        robot,
        FlightPD,
        np.array([0.0, 2.0, 1.0, 0.5]),
        np.array([1, 3, 2, -1.0]),
        "flight",
        0.5,
    )
    real_time_factor(
        "phase A closed loop (stance QP)", robot, phase_a, q_td, v_plus, "stance", 3.0, mu=1.0
    )
    print("\nprofile of the 1 kHz phase-A closed loop (3 s):")
    profile(robot, phase_a, q_td, v_plus, "stance", 3.0, mu=1.0)


if __name__ == "__main__":
    main()
