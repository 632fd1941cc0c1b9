"""The stance QP (pinhop.control.qp): warm-started solve time and iterations, and phase A's
planning.

Run: ``python benchmarks/qp.py``. Prints wall times on this machine (one core):

- the median ``StanceQP.solve`` (stance terms from ``PinnedStance``, closed-form interval and
  warm start, proxsuite update and solve) and its proxsuite iterations along the nominal phase-A
  closed loop (the states the simulator visits);
- the same on 200 seeded random stance states and targets (active set changing every call);
- the proxsuite solve alone (``results.info.solve_time``) on those calls;
- the phase-A controller tick (``PhaseAController.torque``, QP included) over every call the
  simulator makes in that closed loop, and the loop's real-time factor;
- the phase-A planning time (:func:`pinhop.paper.phase_a.controller.plan_phase_a`), free and to the
  paper's theta_eq.
"""

from __future__ import annotations

import math
import time

import numpy as np

from pinhop.contact.laws import touchdown_impact
from pinhop.control.qp.solver import StanceQP
from pinhop.paper.phase_a.controller import PhaseAController, plan_phase_a, pre_impact_state
from pinhop.robot.model import load_acrobot
from pinhop.sim.simulate import simulate

THETA_TD = (math.radians(120.0), math.radians(30.0))
DESCENT = math.radians(-40.0)
THETA2_ROW = np.array([0.0, 0.0, 0.0, 1.0])


def timed_solves(qp: StanceQP, calls) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Wall time [us], proxsuite's own solve time [us] and iterations of each call."""
    wall, inner, iterations = [], [], []
    qp.solver.settings.compute_timings = True
    for args in calls:
        start = time.perf_counter()
        solution = qp.solve(*args)
        wall.append(1e6 * (time.perf_counter() - start))
        inner.append(qp.solver.results.info.solve_time)
        iterations.append(solution.iterations)
    return np.array(wall), np.array(inner), np.array(iterations)


def report(name: str, wall: np.ndarray, inner: np.ndarray, iterations: np.ndarray) -> None:
    print(
        f"{name}: {wall.size} solves, median {np.median(wall):.1f} us (proxsuite alone "
        f"{np.median(inner):.1f} us), iterations median {np.median(iterations):.0f}, "
        f"max {iterations.max()}"
    )


def main() -> None:
    robot = load_acrobot()
    velocity = (2.5 * math.cos(DESCENT), 2.5 * math.sin(DESCENT))
    q, v_minus = pre_impact_state(robot, THETA_TD, velocity, -3.0)
    v_plus = touchdown_impact(robot, q, v_minus, 1.0).v_plus

    for name, target in (("free", None), ("theta2_eq = 112 deg", math.radians(112.0))):
        start = time.perf_counter()
        plan = plan_phase_a(robot, q, v_plus, theta2_target=target)
        print(
            f"phase A planning ({name}): {time.perf_counter() - start:.3f} s, theta_eq = "
            f"{np.degrees(plan.theta_eq).round(3)} deg, T_s = {plan.transition_time} s, "
            f"bump {plan.curve.bump:.4f} rad"
        )

    controller = PhaseAController(robot, theta2_target=math.radians(112.0))
    controller.start(0.0, q, v_plus)
    ticks = []
    torque = controller.torque

    def timed(t: float, q_k: np.ndarray, v_k: np.ndarray, phase: str) -> float:
        begin = time.perf_counter()
        tau = torque(t, q_k, v_k, phase)
        ticks.append(time.perf_counter() - begin)
        return tau

    controller.torque = timed
    start = time.perf_counter()
    traj = simulate(robot, controller, q, v_plus, 3.0, phase="stance", mu=1.0)
    wall = time.perf_counter() - start
    print(
        f"phase A controller tick: median {1e6 * np.median(ticks):.1f} us over {len(ticks)} calls; "
        f"closed loop {traj.t_end:.1f} s simulated in {wall:.2f} s (real-time factor "
        f"{traj.t_end / wall:.1f}, {len(ticks) / traj.t_end:.0f} ticks per simulated s)"
    )
    desired = [
        controller.solve(t, q_k, v_k) for t, q_k, v_k in zip(traj.t, traj.q, traj.v, strict=True)
    ]
    calls = [
        (q_k, v_k, THETA2_ROW, 0.0, s.output_acceleration[0])
        for q_k, v_k, s in zip(traj.q, traj.v, desired, strict=True)
    ]
    report("phase A closed loop (warm started)", *timed_solves(StanceQP(robot, mu=0.9), calls))

    rng = np.random.default_rng(5)
    random_calls = []
    for _ in range(200):
        q_k = np.array([0.0, 0.0, rng.uniform(0.3, math.pi - 0.3), rng.uniform(-2.8, 2.8)])
        v_k = np.array([0.0, 0.0, *rng.uniform(-2.5, 2.5, size=2)])
        random_calls.append((q_k, v_k, THETA2_ROW, 0.0, rng.uniform(-150.0, 150.0)))
    qp = StanceQP(robot, lambda_min=0.4, mu=3.0, torque_limit=80.0)
    report("random states (warm started)", *timed_solves(qp, random_calls))


if __name__ == "__main__":
    main()
