"""Cost of one dynamics evaluation and of one simulated second of passive motion.

Run: ``python benchmarks/simulate.py``. Prints median wall times on this machine (one core).
"""

from __future__ import annotations

import math
import time

import numpy as np
from timing import median_us

from pinhop import load_acrobot, stance_dynamics
from pinhop.simulate import simulate


class Passive:
    def torque(self, t: float, q: np.ndarray, v: np.ndarray, phase: str) -> float:
        return 0.0


def main() -> None:
    robot = load_acrobot()
    q = np.array([0.0, 0.0, 1.2, 0.7])
    v = np.array([0.0, 0.0, 0.8, -0.4])
    flight_us = median_us(lambda: robot.flight_acceleration(q, v, 1.0))
    stance_us = median_us(lambda: stance_dynamics(robot, q, v, 1.0))
    print(f"flight dynamics (aba)        {flight_us:7.1f} us")
    print(f"stance dynamics (eq. (6))    {stance_us:7.1f} us")
    cases = {
        "flight (ballistic, rotating)": (
            np.array([0.0, 2.0, 1.0, 0.5]),
            np.array([1, 3, 2, -1.0]),
            "flight",
            1.0,
        ),
        "stance (passive swing)": (
            np.array([0.0, 0.0, math.pi / 3, 2.0]),
            np.zeros(4),
            "stance",
            0.35,
        ),
    }
    for name, (q0, v0, phase, t_end) in cases.items():
        walls = []
        for _ in range(5):
            start = time.perf_counter()
            traj = simulate(robot, Passive(), q0, v0, t_end, phase=phase)
            walls.append(time.perf_counter() - start)
        wall = float(np.median(walls)) / traj.t_end
        print(
            f"{name:<29s}{wall * 1e3:7.1f} ms per simulated second "
            f"(real-time factor {1 / wall:5.1f}, {traj.t.size / traj.t_end:.0f} steps/s, "
            "DOP853 rtol=atol=1e-10)"
        )


if __name__ == "__main__":
    main()
