"""What more than one test module uses besides fixtures (tests/support is on pytest's
``pythonpath``; under ``--import-mode=importlib`` a test module cannot import another one or
``conftest``): the session gait run's length and the flight tests' perturbed lift-offs."""

from __future__ import annotations

import numpy as np

GAIT_CYCLES = 10


def perturbed_liftoffs(robot, liftoff, count=20, seed=4):
    """Angles +-1 deg, rates +-0.1 rad/s, then theta1dot set for L within +-2 %, foot at 5 mm."""
    q0, v0 = liftoff
    momentum = robot.angular_momentum(q0, v0)
    rng = np.random.default_rng(seed)
    for _ in range(count):
        q, v = q0.copy(), v0.copy()
        q[2:] += np.radians(rng.uniform(-1.0, 1.0, 2))
        v[2:] += rng.uniform(-0.1, 0.1, 2)
        q[1] = 0.005
        k1, k2 = robot.K(q)
        v[2] = (momentum * (1.0 + rng.uniform(-0.02, 0.02)) - k2 * v[3]) / k1
        yield q, v
